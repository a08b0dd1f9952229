# The simulated benchmark (riemann.sim, mug_on_rack) on a 2-core CPU: the CPU preset's
# so2 networks (conf/model/cpu.yaml) with the reach the simulated scenes need, trained in
# minutes from 10 demos. Measured on held-out demos (T seeds 10-14, NP 0-7), 2026-12-16:
# see results in outputs/recipe/ and the lead's notes. Departures from the paper
# (conf/model/paper.yaml) and from cpu.yaml, each measured:
# - so2 backbone, 2-3 layers of degree <= 2 and 8 channels (paper: tp, 4 layers, degree
#   3-4): the CPU budget (cpu.yaml).
# - r1 = 0.16 m (paper 0.2; cpu.yaml 0.06): r1 must take in the whole mug (paper Table 5),
#   whose handle is 11-16 cm from the rim grasp. r1 = 0.06 gave D_geo 2.1-2.5.
# - r2 = 0.03 m (paper 0.02): a 1 cm voxel grid of 4096 points leaves too few points
#   within 2 cm of the grasp for a steady mean.
# - psi1 and psi2 pass messages within 0.08 m (paper 0.07; cpu.yaml 0.06) with up to
#   48 / 64 neighbours: over 3 layers that reaches the handle from the rim. Against 0.06 m
#   (same recipe otherwise) held-out T went from D_geo 0.35 to 0.13 (best epoch; 0.21 at
#   the last), rotation 20 -> 7-12 degrees.
# - 4096 points of a 1 cm voxel grid (paper 8192): half the graph, so an epoch of 10
#   demos is about 5 s on 2 free cores.
# - anchor: false here; the place stage, whose target is ~13 cm from every point, turns it
#   on (model.py): phi and psi1 aim at the cloud point nearest the target and the
#   translation adds the demos' gripper-frame offset.
backbone: so2
saliency:    {layers: 2, max_degree: 1, channels: 8, heads: 1, radius: 0.06, max_neighbors: 32}
translation: {layers: 3, max_degree: 2, channels: 8, heads: 1, radius: 0.08, max_neighbors: 48}
orientation: {layers: 3, max_degree: 2, channels: 8, heads: 1, radius: 0.08, max_neighbors: 64}
r1: 0.16
r2: 0.03
direction: false
anchor: false
orientation_roi: translation
min_roi_points: 16
# phi's point is read near its top-scoring point, not over the whole cloud (the paper's
# "centred on the point with the highest value"): distractors that drew part of the mass
# pulled the whole-cloud mean off the target. With the same weights, physics success in DO
# (python -m riemann.reproduce, results/tables/) went from 0.22 to 0.84 (plane) and 0.30 to
# 0.70 (faucet); a throwaway probe found radii of 3-8 cm alike.
saliency_peak: 0.03
preprocess: {crop_center: [0.0, 0.0, 0.0], crop_side: 2.0, voxel_size: 0.01, max_points: 4096}
