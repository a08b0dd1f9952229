# python -m riemann.reproduce --task plane_on_shelf: demos, one policy per stage, physics evaluation.
task: plane_on_shelf
demos: {setting: T, episodes: 10}  # training seeds 0-9; the recipes validate on seeds 10-14
stages:  # the kind of recipe of each stage (conf/recipe/, docs/recipes.md)
  pick: grasp
  place: place
evaluation:
  settings: [T, NI, NP, DO, ALL]
  episodes: 50  # 20 left intervals 0.4 wide
  seed: 100000
  turns: 1  # turns, modes and refine: see mug_on_rack.yaml
  modes: {pick: 6}
  refine: [pick, place]
baselines:  # python -m riemann.reproduce --task plane_on_shelf --policy NAME: same demos and seeds
  pointnet2:  # the non-equivariant PointNet++ baseline, trained with SE(3) augmentation
    pick: conf/recipe/pointnet2.yaml
    place: conf/recipe/pointnet2.yaml
