# The embedded default of `python -m riemann.fit`: the CPU preset on synthetic mug-rim
# demonstrations (generated on first use), a few minutes on a 2-core CPU.
seed_everything: 0
trainer:
  max_epochs: 40
  accelerator: auto
  devices: 1
  log_every_n_steps: 5
  default_root_dir: outputs/fit
  # true: a CSV log and an offline wandb run under default_root_dir, where the checkpoint
  # callbacks below write too (riemann/fit.py).
  logger: true
  callbacks:
    # last.ckpt after every epoch, for `--ckpt_path outputs/fit/checkpoints/last.ckpt`.
    # (Lightning's `save_last` writes it only in epochs where the monitored metric improved.)
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        filename: last
        enable_version_counter: false
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        monitor: val/geodesic
        mode: min
        filename: "best-{epoch:03d}"
model:
  model_config: conf/model/cpu.yaml
  # The authors' 1e-3 / 5e-4 learn too slowly for a few-minute run of 10 demos.
  lr_saliency: 5.0e-3
  lr_translation: 5.0e-3
  lr_orientation: 5.0e-3
  lr_step_epochs: 30
  axis_weight: 0.1
  position_warmup_epochs: 1
  roi_reference: ground_truth
  # psi1 learns from ROIs off the target by as much as phi's error (1.5 cm per axis), with
  # a dense heat map that rewards the target and not the ROI's centre; psi2 gets a term on
  # every pooled point. Each moved the synthetic test (results/learning/README.md).
  roi_jitter: 0.015
  translation_heatmap_weight: 0.01
  axis_field_weight: 1.0
data:
  root: data
  task: synthetic_mug
  stage: grasp_rim
  setting: T
  synthetic_episodes: 12
  val_fraction: 0.2
  batch_size: 1
  augment: true
