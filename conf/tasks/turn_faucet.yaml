# python -m riemann.reproduce --task turn_faucet: demos, one policy per stage, physics evaluation.
task: turn_faucet
demos: {setting: T, episodes: 10}  # training seeds 0-9; the recipes validate on seeds 10-14
# The shipped checkpoints were trained by the stacks below. A stage names its kind instead
# (grasp, place, turn: conf/recipe/, docs/recipes.md) once it is retrained and shipped
# with it, the tables with it (issue 39).
stages:  # riemann.fit recipes per stage, applied in order, each stack from sim_pick.yaml
  grasp: [conf/recipe/sim_pick.yaml, conf/recipe/sim_anchor.yaml]  # the push pose lies beside the lever, off the cloud
  turn: [conf/recipe/sim_pick.yaml, conf/recipe/sim_turn.yaml, conf/recipe/turn_phi.yaml]  # the direction, re-predicted every control step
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
