# Over conf/recipe/deep_phi.yaml, for the mug place (conf/tasks/mug_on_rack.yaml): in every
# training sample a ball of 4-15 cm around a cloud point within 25 cm of the target keeps
# only 20-100 % of its points (riemann/data/augment.py, LocalThinning), so that phi cannot
# tell the rack's top peg from the middle one by its density. The cameras sample the top
# of the rack more thinly where it stands on the raised quarter of the table (setting NP:
# 28-37 voxels on the top peg against 45-49 in T), and the place trained without this
# put phi on the middle peg 15 cm below in 3 of 20 NP scenes (D_geo about 3). It follows
# the points, not the scene: the rack's points alone gave the same miss, and a T rack's
# top thinned to 60-80 % of its points sent that place to the middle peg too (throwaway
# probes after the expert's pick, /work/diag/s23). Physics success in T / NI / NP / DO /
# ALL: 19 / 18 / 17 / 20 / 10 of 20, place D_geo mean 0.163 / 0.166 / 0.277 / 0.175 /
# 0.256 (without: 19 / 17 / 13 / 19 / 6, 0.156 / 0.161 / 0.773 / 0.249 / 0.887); held-out
# place D_geo T 0.073, NP 0.097 (0.071, 0.093). A milder draw (3 samples in 4, 12 cm, 40 %
# kept at least) fixed one of the 3 NP scenes: 19 / 18 / 13 / 19 / 6.
data:
  local_thinning: {probability: 1.0, min_radius: 0.04, max_radius: 0.15, min_keep: 0.2}
