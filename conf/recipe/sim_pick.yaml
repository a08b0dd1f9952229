# The first recipe of every per-stage stack the shipped checkpoints were trained by (over
# riemann.fit's defaults, conf/fit.yaml and conf/recipe/grasp.yaml, whose additions it
# resets), until the stages are retrained with the recipe kinds (docs/recipes.md): 10 simulated demonstrations in
# setting T (seeds 0-9), validated on 5 more (seeds 10-14; the best epoch by their D_geo is
# kept), all simulated and cached under data/ on first use. The preset is
# conf/model/sim.yaml; training takes about 6 minutes on 2 free cores.
model:
  model_config: conf/model/sim.yaml
  model_overrides: null
  # The authors' 1e-3 / 5e-4 learn too slowly for a few-minute run of 10 demos.
  lr_saliency: 5.0e-3
  lr_translation: 5.0e-3
  lr_orientation: 5.0e-3
  lr_step_epochs: 45
  position_warmup_epochs: 1
  # psi1 learns from ROIs off the target by as much as phi's error, with a dense heat map
  # that rewards the target; psi2 gets a term on every pooled point (results/learning/).
  roi_jitter: 0.015
  loss: {axis_weight: 0.1, heatmap_weight: 0.0, translation_heatmap_weight: 0.01, axis_field_weight: 1.0}
  pool_jitter: 0.0
  ema_decay: null
trainer:
  max_epochs: 60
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
  # none of grasp.yaml's (riemann.fit's default) target augmentations
  color_augmentation: {target_hue: 0.0}
  target_motion: null
