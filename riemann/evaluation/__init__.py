"""Trained policies measured: in physics, and offline on demonstration files.

- :mod:`~riemann.evaluation.networks`: checkpoints as the simulator runner's policies (the
  join of :mod:`riemann.policy` and :mod:`riemann.sim`, which never import each other);
- :mod:`~riemann.evaluation.episodes`: one evaluation's episodes and their resumable log;
- :mod:`~riemann.evaluation.reports`: the episodes aggregated as paper Tables 1-3 report
  them, and the report's files;
- :mod:`~riemann.evaluation.physics`: the three together
  (:func:`~riemann.evaluation.physics.evaluate_in_physics`);
- :mod:`~riemann.evaluation.offline`: a policy scored on demonstration files;
- :mod:`~riemann.evaluation.plots`: the figures.

Nothing is imported here, so that a module of the room loads what it needs alone (the
simulator only for the physics).
"""
