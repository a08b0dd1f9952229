# Small enough to train on 2 CPU cores in minutes. The so2 backbone: on the synthetic
# learning test it trains 2.6x faster than tp side by side and is at least as accurate
# (results/learning/), and predicts in about 60 ms (tp: 115 to 160 ms, two threads;
# results/bench/intel-xeon-2cpu-fused.md).
# 32-48 neighbours per point, not 16: aggregates over more points vary less with the
# sampling, which is what 10 demos of one object otherwise teach the networks to fit.
backbone: so2
saliency:    {layers: 2, max_degree: 1, channels: 8, heads: 1, radius: 0.06, max_neighbors: 32}
translation: {layers: 3, max_degree: 2, channels: 8, heads: 1, radius: 0.06, max_neighbors: 32}
orientation: {layers: 3, max_degree: 2, channels: 8, heads: 1, radius: 0.06, max_neighbors: 48}
r1: 0.06
r2: 0.05
direction: false
# psi2's ROI centred on psi1's translation, not phi's point: psi1 is within 0.5 cm where
# phi is 2-3 cm off, and psi2 learnt from ROIs centred on the target (model.py).
orientation_roi: translation
min_roi_points: 16
preprocess: {crop_center: [0.0, 0.0, 0.0], crop_side: 2.0, voxel_size: null, max_points: 1024}
