# Over a pick's recipe (conf/tasks/mug_on_rack.yaml): farthest-point sampling of the 1 cm
# voxels stops at a spacing of 1.72 cm (preprocess.spacing, riemann/data/sampling.py)
# instead of at sim.yaml's budget of 4096 points. A budget spreads over the whole scene's
# area: in T it stopped at 1.72 cm and left the mug about 100 points, in DO, where
# distractors hide part of the table, at 0.95-1.3 cm and 170-330, and phi, trained on the
# sparse mug, scored the denser one below a distractor (the pick 40-120 cm off in 6 of 20
# DO episodes; a throwaway probe thinned DO scenes alone and phi's top point came back
# onto the mug). The spacing keeps the mug's 100-110 points whatever else is on the table,
# and in T the budget's own points (4080-4100 of its 4096). With the shipped weights and
# the spacing at inference alone, DO went from 13 to 18 of 20. Retrained with it (120
# epochs, best 116; 19.7 min, 1.48 GB): held-out D_geo T 0.167 (0.181 with the budget), NP
# 0.706 (0.374); physics success T / NI / NP / DO / ALL 19 / 17 / 13 / 19 / 6 of 20
# (20 / 18 / 9 / 13 / 5), pick D_geo mean T 0.171 (0.189), NP 0.561 (0.967), DO 0.207
# (0.776); results/tables/. Measured and dropped: a 2 cm voxel grid alone (psi2 35-50
# degrees off on validation demos; T 11 of 20) and a greedy net of random order (noisier
# than farthest-point samples; 20 / 15 / 7 / 15 / 4). The place keeps every voxel
# instead (deep_phi.yaml).
model:
  model_overrides:
    preprocess: {spacing: 0.0172, max_points: null}
