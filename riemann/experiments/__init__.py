"""The experiments: the paper's tables reproduced, and the ablation sweeps.

- :mod:`~riemann.experiments.presets`: the task presets ``conf/tasks/<task>.yaml`` and where
  each policy's results lie;
- :mod:`~riemann.experiments.reproduction`: one task's stages trained, shipped and evaluated
  (the command line: :mod:`riemann.reproduce`);
- :mod:`~riemann.experiments.paper_tables`: Tables 1-3 from the evaluations, beside
  :mod:`~riemann.experiments.paper`, the paper's own numbers;
- :mod:`~riemann.experiments.sweep`: ablations as resumable Optuna studies (the scripts:
  ``sweeps/``).
"""
