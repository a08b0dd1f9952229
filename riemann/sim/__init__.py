"""The simulated benchmark of paper section 5.1 in SAPIEN 3 (see ``shared/design.md`` 5).

``make(task, setting, seed)`` returns an :class:`~riemann.sim.env.Env` with ``.stages``,
``.observe() -> (xyz, rgb)``, ``.expert(stage) -> {"pose", "direction"}`` and
``.execute(stage, pose, direction=None) -> {"success", "reason"}``; ``make`` also takes
``n_points`` (8192), ``user_mesh`` (a target-object mesh file), ``instance`` (force a named
instance, e.g. a Table 6 mug) and ``table_share`` (see :mod:`.cameras`).

Set-up: ``bash scripts/setup-sim.sh`` puts the Panda URDFs and meshes in
``<venv>/share/riemann/panda`` (or point ``RIEMANN_PANDA_ASSETS`` at a folder holding
them); rendering needs a Vulkan driver (Mesa >= 23 on a CPU-only machine).

Seed ranges: episode seeds 0 to 99 999 are for demonstrations (``DEMO_SEEDS``), seeds from
100 000 on (``TEST_SEED_START``) for tests and evaluation; nothing enforces this.

Modules: :mod:`.settings` (tasks, settings, seeds, layout sampler), :mod:`.table` (ring
table), :mod:`.builder` (SAPIEN scene and actors), :mod:`.robot` (Panda arm, floating
hand), :mod:`.cameras` (six RGB-D views, fused cloud), :mod:`.tasks` (expert and physics
checks, one module per task), :mod:`.env` (the episode API), :mod:`.oracle` (the oracle
table and figures: ``python -m riemann.sim.oracle``).
"""

from riemann.sim.builder import RenderDeviceError
from riemann.sim.env import Env, InfeasibleLayout, make
from riemann.sim.settings import DEMO_SEEDS, SETTINGS, STAGES, TASKS, TEST_SEED_START

__all__ = [
    "DEMO_SEEDS",
    "SETTINGS",
    "STAGES",
    "TASKS",
    "TEST_SEED_START",
    "Env",
    "InfeasibleLayout",
    "RenderDeviceError",
    "make",
]
