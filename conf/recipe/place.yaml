# Every stage that sets a held object down on a receiver (the mug on its rack, the plane
# on its shelf), over conf/fit.yaml. The target lies in free space, ~13 cm from every cloud
# point: phi and psi1 aim at an anchor on the receiver. What each choice is for, and what
# it measured: docs/recipes.md.
model:
  model_config: conf/model/sim.yaml
  model_overrides:
    anchor: true
    # phi tells the receiver's part (the rack's top peg, the shelf's front) from the rest
    # by shape: 4 layers of 10 cm, 40 cm of reach.
    saliency: {layers: 4, radius: 0.1, max_neighbors: 32}
    # No grid on world axes (grasp.yaml); 1 cm spacing keeps the pegs' shape.
    preprocess: {voxel_size: null, spacing: 0.01, max_points: null}
  lr_saliency: 5.0e-3
  lr_translation: 5.0e-3
  lr_orientation: 5.0e-3
  lr_step_epochs: 30
  position_warmup_epochs: 1
  roi_jitter: 0.015
  loss: {axis_weight: 0.1, heatmap_weight: 0.01, translation_heatmap_weight: 0.01, axis_field_weight: 1.0}
trainer:
  max_epochs: 40
data:
  root: data
  task: mug_on_rack
  stage: place
  setting: T
  simulated_episodes: 15
  episodes: 10
  val_setting: null
  val_fraction: 0.34
  batch_size: 1
  augment: true
  # density tells no part of the receiver from another: a ball near the target thinned
  local_thinning: {probability: 1.0, min_radius: 0.04, max_radius: 0.15, min_keep: 0.2}
