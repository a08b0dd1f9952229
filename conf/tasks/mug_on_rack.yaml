# python -m riemann.reproduce --task mug_on_rack: demos, one policy per stage, physics evaluation.
task: mug_on_rack
demos: {setting: T, episodes: 10}  # training seeds 0-9; the recipes validate on seeds 10-14
# The shipped checkpoints were trained by the stacks below. A stage names its kind instead
# (grasp, place, turn: conf/recipe/, docs/recipes.md) once it is retrained and shipped
# with it, the tables with it (issue 39).
stages:  # riemann.fit recipes per stage, applied in order, each stack from sim_pick.yaml
  # NI: new mug colours; a dense heat map keeps phi's peak on the mug, not the table; NP:
  # the mug turned at random on the table in half the samples, psi2 trained off the point;
  # DO: the mug as dense whatever else is on the table
  pick:
    - conf/recipe/sim_pick.yaml
    - conf/recipe/target_colour.yaml
    - conf/recipe/phi_heatmap.yaml
    - conf/recipe/target_motion.yaml
    - conf/recipe/pool_jitter.yaml
    - conf/recipe/even_spacing.yaml
  # phi tells the top peg from the lower ones, by their shape and not their density
  place: [conf/recipe/sim_pick.yaml, conf/recipe/sim_anchor.yaml, conf/recipe/deep_phi.yaml, conf/recipe/local_thinning.yaml]
evaluation:
  settings: [T, NI, NP, DO, ALL]
  episodes: 20
  seed: 100000
  turns: 8  # each stage's first prediction averages 8 turns of the scene
  # then registration onto the demos refines its pose (riemann/policy/registration.py)
  refine: [pick, place]
  # and the place is moved by how the mug sits in the hand against how it sat in the place
  # demos' (in_hand, the default; riemann/policy/registration.py). Against the grasp's pose
  # instead, the demos' own slip (D_geo about 0.02) was counted twice: T place D_geo median
  # 0.019 -> 0.030 and 89 -> 87 successes of 100.
baselines:  # python -m riemann.reproduce --task mug_on_rack --policy NAME: same demos and seeds
  pointnet2:  # the non-equivariant PointNet++ baseline, trained with SE(3) augmentation
    pick: conf/recipe/pointnet2.yaml
    place: conf/recipe/pointnet2.yaml
