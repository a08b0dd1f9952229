# Paper Table 4 (simulation): 4 layers, max type-l 4 / 3 / 4, 1 head, 8 channels,
# message-passing radius 0.1 / 0.07 / 0.07 m; r1 = 0.2 m, r2 = 0.02 m. Neighbour cap and
# the 1 cm voxel grid of 8192-point scenes follow the authors' code (which allows up to
# 513 neighbours; 32 here keeps the graph tractable).
backbone: tp
saliency:    {layers: 4, max_degree: 4, channels: 8, heads: 1, radius: 0.10, max_neighbors: 32}
translation: {layers: 4, max_degree: 3, channels: 8, heads: 1, radius: 0.07, max_neighbors: 32}
orientation: {layers: 4, max_degree: 4, channels: 8, heads: 1, radius: 0.07, max_neighbors: 32}
r1: 0.2
r2: 0.02
direction: false
min_roi_points: 16
saliency_peak: 0.03  # B_ROI centred on the point with the highest value (conf/model/sim.yaml)
preprocess: {crop_center: [0.0, 0.0, 0.0], crop_side: 2.0, voxel_size: 0.01, max_points: 8192}
