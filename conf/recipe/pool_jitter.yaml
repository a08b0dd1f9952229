# Over a pick's recipe (conf/tasks/mug_on_rack.yaml): in training, psi2's ROI and its r2
# pooling are centred on the true point moved by Gaussian noise of 2 cm per axis, as at
# inference they follow psi1's point (riemann/policy/output.py, TeacherForcing.on). With
# both on the true point psi2 had learned the grasp's axes only within r2 of it: on held-out
# NP demos its rotation was 41 degrees off at psi1's point (3 cm off there) and 9.5 at the
# true one. With the jitter: held-out D_geo T 0.181 (0.220 without), NP 0.374 (0.715;
# rotation 21.4 degrees, 8.5 at the true point); physics success in T / NI / NP / DO / ALL
# 20 / 18 / 9 / 13 / 5 of 20 (20 / 16 / 4 / 15 / 6 without; results/tables/). 180 epochs
# instead of 120 (LR step at 135, the best epoch by T validation kept) gave held-out NP
# 0.977 and 20 / 14 / 3 / 12 / 7.
model:
  pool_jitter: 0.02
