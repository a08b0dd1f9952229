# The trainer of `python -m riemann.fit`. Its default model and data (the embedded default:
# the mug_on_rack pick stage from 10 simulated demonstrations) are conf/recipe/grasp.yaml,
# the second default config file; `--config RECIPE` overrides them (conf/recipe/).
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
    # At the end: held-out T and NP demos of a simulated task scored, the physics command.
    - class_path: riemann.training.callbacks.HeldOutSummary
