"""Training with Lightning: the module around a policy (:mod:`~riemann.training.module`), the
callbacks that make checkpoints record their demonstrations and training time
(:mod:`~riemann.training.callbacks`), and ``riemann.fit`` run as a child process for the
commands that train many policies (:mod:`~riemann.training.runs`). The command line is
:mod:`riemann.fit`.
"""
