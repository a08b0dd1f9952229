# The non-equivariant baseline (riemann/policy/baseline.py): PointNet++ with single-scale
# grouping on the clouds RiEMann's sim preset sees (conf/model/sim.yaml: 4096 points of a
# 1 cm voxel grid of the 2 m crop), a heat map over the first level's 512 centres and a 6D
# rotation head. Its first level's 4 cm balls match RiEMann's phi reach; the second's
# 12 cm take in the whole mug, as RiEMann's r1 does.
policy: pointnet2
sa1: {centres: 512, radius: 0.04, max_neighbors: 32, channels: [32, 64]}
sa2: {centres: 128, radius: 0.12, max_neighbors: 48, channels: [64, 128]}
global_channels: 256
head_channels: 128
direction: false
preprocess: {crop_center: [0.0, 0.0, 0.0], crop_side: 2.0, voxel_size: 0.01, max_points: 4096}
