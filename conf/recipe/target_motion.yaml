# Over a pick's recipe (conf/tasks/mug_on_rack.yaml): in half the training samples the
# target object's points turn at random on the table, the target pose with them
# (riemann/data/augment.py, TargetMotion). Equivariance covers a rigid motion of the whole
# scene, not a mug tipped over on a level table (setting NP), which the 10 upright demos
# never show; the pick without this term put phi 14.9 cm off on held-out NP demos. The
# turned samples need twice the epochs: with 60 (step at 45), held-out NP fell to 1.04 but
# T rose to 0.35 and physics success was 20 / 13 / 3 / 17 / 2 of 20. With 120 (step at 90):
# held-out D_geo T 0.220 (0.223 without), NP 0.715 (1.350; phi 3.0 cm off), physics success
# in T / NI / NP / DO / ALL 20 / 16 / 4 / 15 / 6 of 20 (19 / 15 / 1 / 18 / 3 without),
# 21.6 min of training (results/tables/); with probability 0.75 instead, 20 / 16 / 5 / 13 / 5
# (held-out NP 1.18). Needs demos with the renderer's target mask.
data:
  target_motion: {probability: 0.5}
trainer:
  max_epochs: 120
model:
  lr_step_epochs: 90
