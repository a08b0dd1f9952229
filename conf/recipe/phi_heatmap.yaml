# Over a pick's recipe (conf/tasks/mug_on_rack.yaml): a dense heat map on phi, the KL
# between its softmax over the cloud and a 1 cm Gaussian around the grasp point
# (riemann/policy/loss.py). Algorithm 1 supervises only phi's softmax-weighted mean, which
# a broad map spread over the mug and the table beside it can match: the mug pick without
# this term missed the mug by over 20 cm in 21 of the 100 test episodes; in 10 of the 11
# probed (a throwaway probe), phi's top point was on the table top (0.42-1.0 of its mass on
# the table), and saliency_peak (conf/model/sim.yaml) reads phi there. With it, held-out
# saliency error fell from 12-13 cm to 1.1 cm (T) and physics success from
# 17 / 11 / 3 / 14 / 4 to 19 / 15 / 1 / 18 / 3 of 20 in T / NI / NP / DO / ALL
# (results/tables/). Mugs on their side are still missed (held-out NP: phi 14.9 cm off).
model:
  loss: {heatmap_weight: 0.01}  # merged into sim_pick.yaml's loss
