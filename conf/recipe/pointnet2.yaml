# The non-equivariant baseline's recipe for every stage (over conf/fit.yaml and
# conf/recipe/grasp.yaml, whose additions it resets; the turn stage adds
# conf/recipe/turn.yaml for its direction): the same 10 demos and validation as RiEMann, each training sample moved by
# a random rigid motion (uniform SO(3) about the cloud's centroid, up to 10 cm of shift),
# as the paper's PerAct-with-augmentation row. A forward and backward pass is ~20 ms on
# 2 cores, so it gets far more epochs than RiEMann in about the same minutes (mug pick,
# 300 epochs: held-out val D_geo 2.9 -> 0.41 at best, still falling after the lr step).
model:
  model_config: conf/model/pointnet2.yaml
  model_overrides: null
  lr_translation: 1.0e-3
  lr_orientation: 1.0e-3
  lr_step_epochs: 250
  position_warmup_epochs: 0
  roi_jitter: 0.0  # RiEMann's teacher forcing: no ROI here
  pool_jitter: 0.0
  ema_decay: null
  loss:
    axis_weight: 0.1
    heatmap_weight: 0.05
    heatmap_sigma: 0.02
    translation_heatmap_weight: 0.0
    axis_field_weight: 0.0
trainer:
  max_epochs: 400
  check_val_every_n_epoch: 2
data:
  batch_size: 4
  pose_augmentation: {max_angle_deg: 180.0, max_shift: 0.1}
  # not grasp.yaml's (riemann.fit's default) target augmentations: the paper's baseline
  color_augmentation: {target_hue: 0.0}
  target_motion: null
