"""The RiEMann policy: its configuration, its three steps, its loss.

- :mod:`riemann.policy.config`: :class:`PolicyConfig` (a model YAML) and :class:`LossConfig`;
- :mod:`riemann.policy.model`: :class:`RiEMannPolicy` (locate, translate, orient) and
  :class:`TeacherForcing`;
- :mod:`riemann.policy.loss`: Algorithm 1's loss and its dense terms;
- :mod:`riemann.policy.segments`: the per-cloud reductions the steps are made of.

Pre-processing (crop, voxel grid, point budget) is the data layer's
(:func:`riemann.data.pointcloud.preprocess_cloud`), configured by the policy's
``preprocess`` section, so that demos and the simulator share it without the networks.
"""

from riemann.policy.config import LossConfig, PolicyConfig
from riemann.policy.loss import policy_loss
from riemann.policy.model import PolicyOutput, RiEMannPolicy, TeacherForcing

__all__ = [
    "LossConfig",
    "PolicyConfig",
    "PolicyOutput",
    "RiEMannPolicy",
    "TeacherForcing",
    "policy_loss",
]
