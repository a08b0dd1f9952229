# Over a stage's recipe (conf/tasks/mug_on_rack.yaml): the target object's points turned
# to a random hue in every training sample (riemann/data/augment.py, target_hue), so that
# phi finds the mug by its shape, not its colour. The training mug is blue and the new
# ones (NI) red, green and yellow; the scene-wide hue shift of the paper's augmentation
# keeps the mug's colour against the table's, and the pick trained with it alone found
# none of them (NI pick D_geo 2.39). A shift of the whole scene over the full colour circle
# instead (hue 0.5, hsv_probability 1.0) left it nothing to learn from in 60 epochs (val
# D_geo 2.3-3.0), and so did this one with the 2-layer phi of 6 cm of conf/model/sim.yaml
# (saliency 48 cm off at epoch 12, 8 cm with the scene-wide shift alone): phi needs a third
# layer and 8 cm of reach to find the mug by its shape. Needs demos with the renderer's
# target mask (riemann.demos writes it).
model:
  model_overrides:
    saliency: {layers: 3, radius: 0.08, max_neighbors: 32}
data:
  color_augmentation: {target_hue: 0.5}
