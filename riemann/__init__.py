"""RiEMann: SE(3)-equivariant robot manipulation from scene point clouds (CoRL 2024)."""

from riemann import geometry
from riemann.config import PolicyConfig
from riemann.model import PolicyOutput, RiEMannPolicy

__all__ = ["PolicyConfig", "PolicyOutput", "RiEMannPolicy", "geometry"]
