# Every stage whose target is a grasp of an object (the mug's pick, the plane's pick, the
# faucet's grasp), over conf/fit.yaml, and the embedded default of `python -m riemann.fit`:
# the mug_on_rack pick from 10 simulated demonstrations in setting T (seeds 0-9), validated
# on 5 more (seeds 10-14; the best epoch by their D_geo is kept), simulated and cached under
# data/ on first use. What each choice is for, and what it measured: docs/recipes.md.
model:
  model_config: conf/model/sim.yaml
  model_overrides:
    # phi and psi1 aim at a cloud point near the target; the translation adds the demos'
    # offset in the gripper's frame (a TCP inside a fuselage or beside a lever).
    anchor: true
    # phi finds the object by its shape anywhere in the scene: 3 layers of 8 cm.
    saliency: {layers: 3, radius: 0.08, max_neighbors: 32}
    # No grid on world axes: farthest-point sampling of the camera points from the point
    # nearest their centroid, stopped at an even spacing, commutes with rigid motions.
    preprocess: {voxel_size: null, spacing: 0.0172, max_points: null}
  lr_saliency: 5.0e-3
  lr_translation: 5.0e-3
  lr_orientation: 5.0e-3
  lr_step_epochs: 90
  position_warmup_epochs: 1
  # psi1's ROI off the target by as much as phi's error, psi2's pooling off it by psi1's.
  roi_jitter: 0.015
  pool_jitter: 0.02
  # a dense heat map on phi and on psi1, and psi2's axes on every pooled point
  loss: {axis_weight: 0.1, heatmap_weight: 0.01, translation_heatmap_weight: 0.01, axis_field_weight: 1.0}
  # the weights validated and shipped: their moving average over ~10 epochs, not the last
  # step's (two trainings of the same recipe differed by 4 of 10 new mugs)
  ema_decay: 0.99
trainer:
  max_epochs: 120
data:
  root: data
  task: mug_on_rack
  stage: pick
  setting: T
  simulated_episodes: 15
  episodes: 10
  val_setting: null
  val_fraction: 0.34  # the last 5 of the 15 episodes
  batch_size: 1
  augment: true
  # the object's own colour turned at random (new instances), and the object turned at
  # random on the table in half the samples (new poses: tipped, lying), its target with it
  color_augmentation: {target_hue: 0.5}
  target_motion: {probability: 0.5}
