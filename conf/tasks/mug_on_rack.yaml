# python -m riemann.reproduce --task mug_on_rack: demos, one policy per stage, physics evaluation.
task: mug_on_rack
demos: {setting: T, episodes: 10}  # training seeds 0-9; the recipes validate on seeds 10-14
stages:  # the kind of recipe of each stage (conf/recipe/, docs/recipes.md)
  pick: grasp
  place: place
evaluation:
  settings: [T, NI, NP, DO, ALL]
  episodes: 20
  seed: 100000
  turns: 1  # one reading of the scene; the pre-processing commutes with rigid motions
  modes: {pick: 6}  # the pick reads the scene from phi's 6 strongest modes, and
  # registration onto the demos (riemann/policy/registration.py) keeps the reading that
  # fits them best and refines its pose
  refine: [pick, place]
  # and the place is moved by how the mug sits in the hand against how it sat in the place
  # demos' (in_hand, the default; riemann/policy/registration.py)
baselines:  # python -m riemann.reproduce --task mug_on_rack --policy NAME: same demos and seeds
  pointnet2:  # the non-equivariant PointNet++ baseline, trained with SE(3) augmentation
    pick: conf/recipe/pointnet2.yaml
    place: conf/recipe/pointnet2.yaml
