# python -m riemann.reproduce --task turn_faucet: demos, one policy per stage, physics evaluation.
task: turn_faucet
demos: {setting: T, episodes: 10}  # training seeds 0-9; the recipes validate on seeds 10-14
stages:  # the kind of recipe of each stage (conf/recipe/, docs/recipes.md)
  grasp: grasp
  turn: turn  # the grasp's recipe and the direction, re-predicted every control step
evaluation:
  settings: [T, NI, NP, DO, ALL]
  episodes: 20
  seed: 100000
  turns: 1
  # No registration (riemann/policy/registration.py): the lever turns on the base (its
  # angle differs per scene), so the grasp's template mixes its angles.
  refine: []
baselines:  # python -m riemann.reproduce --task turn_faucet --policy NAME: same demos and seeds
  pointnet2:  # the non-equivariant PointNet++ baseline, trained with SE(3) augmentation
    grasp: conf/recipe/pointnet2.yaml
    turn: [conf/recipe/pointnet2.yaml, conf/recipe/turn.yaml]  # + the direction
