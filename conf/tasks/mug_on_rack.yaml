# python -m riemann.reproduce --task mug_on_rack: demos, one policy per stage, physics evaluation.
task: mug_on_rack
demos: {setting: T, episodes: 10}  # training seeds 0-9; the recipes validate on seeds 10-14
stages: {pick: grasp, place: place}  # kinds of recipe (conf/recipe/; place: grasp + place)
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
