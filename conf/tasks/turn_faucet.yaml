# python -m riemann.reproduce --task turn_faucet: demos, one policy per stage, physics evaluation.
task: turn_faucet
demos: {setting: T, episodes: 10}  # training seeds 0-9; the recipes validate on seeds 10-14
stages: {grasp: grasp, turn: turn}  # kinds of recipe (conf/recipe/; turn: grasp + turn)
evaluation:
  settings: [T, NI, NP, DO, ALL]
  episodes: 20
  seed: 100000
  turns: 8  # each stage's first prediction averages 8 turns of the scene
  # No registration (riemann/policy/registration.py): the lever turns on the base (its
  # angle differs per scene), so the grasp's template mixes its angles, and refined NP
  # grasps hit 4 of 6 in a scratch run (the same 6 episodes: 6 of 6 without). The turn's
  # D_geo fell from 0.07-0.14 to 0.002-0.05 refined, its outcomes unchanged.
  refine: []
baselines:  # python -m riemann.reproduce --task turn_faucet --policy NAME: same demos and seeds
  pointnet2:  # the non-equivariant PointNet++ baseline, trained with SE(3) augmentation
    grasp: conf/recipe/pointnet2.yaml
    turn: [conf/recipe/pointnet2.yaml, conf/recipe/turn.yaml]  # + the direction
