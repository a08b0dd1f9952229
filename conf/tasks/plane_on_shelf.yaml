# python -m riemann.reproduce --task plane_on_shelf: demos, one policy per stage, physics evaluation.
task: plane_on_shelf
demos: {setting: T, episodes: 10}  # training seeds 0-9; the recipes validate on seeds 10-14
# The shipped checkpoints were trained by the stacks below. A stage names its kind instead
# (grasp, place, turn: conf/recipe/, docs/recipes.md) once it is retrained and shipped
# with it, the tables with it (issue 39).
stages:  # riemann.fit recipes per stage, applied in order, each stack from sim_pick.yaml
  pick: [conf/recipe/sim_pick.yaml, conf/recipe/sim_anchor.yaml]  # the TCP is inside the fuselage
  # phi of 40 cm of reach, as the mug's place: with sim_anchor's 24 cm the place read
  # the shelf the wrong way round where it stands at a new yaw (NP, ALL: rotation off
  # by 100-170 degrees, the anchor on its far side; 14 of 19 ALL failures in 50)
  # and the voxel grid laid in a random frame for every sample (turned scenes: random_grid.yaml)
  place:
    - conf/recipe/sim_pick.yaml
    - conf/recipe/sim_anchor.yaml
    - conf/recipe/deep_phi.yaml
    - conf/recipe/local_thinning.yaml
    - conf/recipe/random_grid.yaml
evaluation:
  settings: [T, NI, NP, DO, ALL]
  episodes: 50  # 20 left intervals 0.4 wide
  seed: 100000
  turns: 8  # turns and refine: see mug_on_rack.yaml
  refine: [pick, place]
baselines:  # python -m riemann.reproduce --task plane_on_shelf --policy NAME: same demos and seeds
  pointnet2:  # the non-equivariant PointNet++ baseline, trained with SE(3) augmentation
    pick: conf/recipe/pointnet2.yaml
    place: conf/recipe/pointnet2.yaml
