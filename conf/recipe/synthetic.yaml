# The synthetic mug-rim fixture's recipe (riemann.data.synthetic): the CPU preset on 12
# generated episodes, over conf/fit.yaml and conf/recipe/grasp.yaml (riemann.fit's
# defaults; their target augmentations reset: the fixture has no target mask). The fast
# tests and the synthetic learning test (tests/test_learning.py) train with it.
model:
  model_config: conf/model/cpu.yaml
  model_overrides: null
  # The authors' 1e-3 / 5e-4 learn too slowly for a few-minute run of 10 demos.
  lr_saliency: 5.0e-3
  lr_translation: 5.0e-3
  lr_orientation: 5.0e-3
  lr_step_epochs: 30
  position_warmup_epochs: 1
  # psi1 learns from ROIs off the target by as much as phi's error (1.5 cm per axis), with
  # a dense heat map that rewards the target and not the ROI's centre; psi2 gets a term on
  # every pooled point. Each moved the synthetic test (results/learning/README.md).
  roi_jitter: 0.015
  loss: {axis_weight: 0.1, heatmap_weight: 0.0, translation_heatmap_weight: 0.01, axis_field_weight: 1.0}
  pool_jitter: 0.0
  ema_decay: null
trainer:
  max_epochs: 60
data:
  root: data
  task: synthetic_mug
  stage: grasp_rim
  setting: T
  synthetic_episodes: 12
  simulated_episodes: 0
  val_setting: null
  val_episodes: null
  val_fraction: 0.2
  batch_size: 1
  augment: true
  # grasp.yaml's (riemann.fit's default) need the renderer's target mask
  color_augmentation: {target_hue: 0.0}
  target_motion: null
