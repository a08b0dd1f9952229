# The embedded default of `python -m riemann.fit` (over conf/fit.yaml): the mug_on_rack pick
# stage from 10 simulated demonstrations in setting T (seeds 0-9, simulated and cached under
# data/ on first use), validated on 5 NP demonstrations. INTERIM: being tuned this session.
model:
  model_config: conf/model/cpu.yaml
  model_overrides:
    r1: 0.16
    r2: 0.03
    preprocess: {voxel_size: 0.01, max_points: 4096}
    translation: {radius: 0.08, max_neighbors: 48}
    orientation: {radius: 0.08, max_neighbors: 64}
  lr_saliency: 5.0e-3
  lr_translation: 5.0e-3
  lr_orientation: 5.0e-3
  lr_step_epochs: 30
  axis_weight: 0.1
  position_warmup_epochs: 1
  roi_reference: ground_truth
  roi_jitter: 0.015
  translation_heatmap_weight: 0.01
  axis_field_weight: 1.0
data:
  root: data
  task: mug_on_rack
  stage: pick
  setting: T
  episodes: 10
  simulated_episodes: 10
  val_setting: NP
  val_episodes: 5
  batch_size: 1
  augment: true
