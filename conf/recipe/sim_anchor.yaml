# Stages whose target lies off the cloud (over conf/recipe/sim_pick.yaml): the place
# stages (the hand ~13 cm from every cloud point), the faucet's push pose (the closed
# fingers 1.3 cm beside the lever) and the plane's pick (the TCP inside the fuselage, 2.3 cm
# below its top; sim_pick's grasps sat 0.9 cm high, where the plane slid out of the hand).
# phi and psi1 aim at an anchor, a cloud point near the target (a point of the rack's top
# peg, the shelf, the lever's side, the fuselage's top) and the translation adds the
# demos' gripper-frame offset (conf/model/sim.yaml, riemann/policy/model.py). A
# softmax-weighted mean of surface points cannot reach a point in free space: on the
# faucet the pick recipe's push pose sat 1.4 cm into the lever (0 of 20 grasps in physics),
# this one 0.5-0.7 cm off (7 and 17 of 20 in two trainings); see results/tables/. The anchor
# of a demo is the cloud point nearest t + R c, c a constant query set from the demos
# (riemann/module.py), so that it is the same point of the receiver in every demo.
model:
  model_config: conf/model/sim.yaml
  model_overrides:
    anchor: true
    # phi must find the anchor in the whole scene: a third layer and 8 cm of reach (two
    # layers of 6 cm left it 24 cm off on the rack), and a dense heat map on the anchor.
    saliency: {layers: 3, radius: 0.08, max_neighbors: 32}
  loss: {heatmap_weight: 0.01}  # merged into sim_pick.yaml's loss
  lr_step_epochs: 30
trainer:
  max_epochs: 40
