# Place stages, the anchor (over conf/recipe/sim_pick.yaml): the hand's target is
# ~13 cm from every cloud point, so phi and psi1 aim at the cloud point nearest it (a point
# of the rack's top peg) and the translation adds the demos' gripper-frame offset
# (conf/model/sim.yaml, riemann/policy/model.py). Measured 2026-12-16 on 10 T demos (40 epochs,
# 7 min on 1 thread, the other core busy): held-out T mean D_geo 0.18 (median 0.17) at the
# best epoch, 0.78 at the last; NP 0.52 (median 0.20). Without the anchor: 2.46.
model:
  model_config: conf/model/sim.yaml
  model_overrides:
    anchor: true
    # phi must find the peg tip in the whole scene: a third layer and 8 cm of reach (two
    # layers of 6 cm left it 24 cm off, D_geo 0.70), and a dense heat map on the anchor.
    saliency: {layers: 3, radius: 0.08, max_neighbors: 32}
  loss: {heatmap_weight: 0.01}  # merged into sim_pick.yaml's loss
  lr_step_epochs: 30
trainer:
  max_epochs: 40
data:
  stage: place
