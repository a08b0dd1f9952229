# The embedded default of `python -m riemann.fit` (over conf/fit.yaml), and the recipe of
# every stage whose target lies on the cloud (pick, grasp): 10 simulated demonstrations in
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
  loss: {axis_weight: 0.1, translation_heatmap_weight: 0.01, axis_field_weight: 1.0}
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
