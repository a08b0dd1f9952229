# Over conf/recipe/sim_anchor.yaml, for the mug place (conf/tasks/mug_on_rack.yaml): phi of
# 4 layers of 10 cm (40 cm of reach, sim_anchor's 3 of 8 cm: 24 cm), so that it tells the
# rack's top peg, 7 cm below the pole's end, from the lower pegs 15 and 28 cm down and from
# the base. With 24 cm its top-scoring points were on a lower peg in 3 of 12 T scenes and
# on the base in 8 of 10 DO scenes (a throwaway probe after the expert's pick); with 40 cm the place's T
# D_geo went from 0.551 to 0.198 in physics and the task's T / NI / NP success from 0.55 /
# 0.40 / 0.10 to 0.80 / 0.65 / 0.20 (DO 0.15 -> 0, ALL 0.10 both).
# Every voxel of the 1 cm grid is kept (max_points: null; 5900-6500 points, sim.yaml's
# budget is 4096). Farthest-point sampling spaces points evenly by area, and the table's
# points are sparser than the voxels in T (the cameras give it a fixed share): a budget of
# 4096 then left the rack about 230 points in T and 600-660 in DO, where distractors hide
# part of the table (a throwaway probe, seeds 100000-1), so that the rack looked new to
# phi in DO. The voxel grid alone keeps an object's density whatever else is in the scene.
model:
  model_overrides:
    saliency: {layers: 4, radius: 0.1, max_neighbors: 32}
    preprocess: {max_points: null}
