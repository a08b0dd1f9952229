"""RiEMann: SE(3)-equivariant robot manipulation from scene point clouds (CoRL 2024).

The policy's names load on first use, so that the data layer (``riemann.data``) and the
simulator (``riemann.sim``) import without the network package.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "PolicyConfig": "riemann.policy",
    "PolicyOutput": "riemann.policy",
    "RiEMannPolicy": "riemann.policy",
    "PointNetPolicy": "riemann.policy",
    "load_policy": "riemann.policy",
    "geometry": "riemann.geometry",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module 'riemann' has no attribute {name!r}")
    module = importlib.import_module(_LAZY[name])
    return module if name == "geometry" else getattr(module, name)
