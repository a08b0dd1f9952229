# Small enough to train on 2 CPU cores in minutes (tensor-product backbone).
backbone: tp
saliency:    {layers: 2, max_degree: 1, channels: 8, heads: 1, radius: 0.06, max_neighbors: 16}
translation: {layers: 2, max_degree: 1, channels: 8, heads: 1, radius: 0.04, max_neighbors: 16}
orientation: {layers: 2, max_degree: 2, channels: 8, heads: 1, radius: 0.04, max_neighbors: 16}
r1: 0.12
r2: 0.03
direction: false
offset: false
min_roi_points: 16
preprocess: {crop_center: [0.0, 0.0, 0.0], crop_side: 2.0, voxel_size: null, max_points: 1024}
