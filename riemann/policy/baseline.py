"""A non-equivariant baseline: PointNet++ regressing the target RiEMann predicts.

The paper's claim is that equivariance, not data, carries a policy to new poses: its
tables put RiEMann beside baselines trained with SE(3) augmentation (PerAct with
augmentation). This is that row for our benchmark: the same demos, DataModule, runner,
evaluation and checkpoint contract, a plain point-cloud network, trained on demos moved by
random rigid motions (:class:`riemann.data.augment.PoseAugmentation`).

The network (PointNet++ with single-scale grouping, Qi et al. 2017; its layers are
torch_geometric's :class:`~torch_geometric.nn.PointNetConv`):

1. two set abstractions: farthest-point centres, each the max-pooled MLP of its
   neighbours' features and offsets ``p_j - p_i`` within a radius;
2. a global feature: an MLP of the second level's features and absolute positions,
   max-pooled over the cloud;
3. a heat map over the first level's centres (their features, the second level's
   interpolated to them, the global feature); the translation is its softmax-weighted
   mean of centres plus a regressed offset (a place stage's hand lies ~13 cm off the
   cloud);
4. a rotation head on the heat-map-pooled local feature and the global one: a 6D output
   made a rotation by Gram-Schmidt (Zhou et al. 2019), with three more numbers for the
   direction of a closed-loop stage.

Relative offsets make the set abstractions translation-equivariant; nothing makes the
network rotation-equivariant: that is what it is here to show
(``tests/test_baseline.py``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml
from scipy.spatial import cKDTree
from torch import nn
from torch.nn import functional as F
from torch_geometric.nn import MLP, PointNetConv

from riemann.data.batch import PointBatch, as_point_batch
from riemann.data.pointcloud import PreprocessConfig
from riemann.data.sampling import farthest_point_indices
from riemann.geometry import make_pose
from riemann.policy.config import LossConfig, build_config, deep_merge, resolve_config_path
from riemann.policy.contract import ScenePolicy
from riemann.policy.loss import gaussian_heatmap_divergence
from riemann.policy.segments import segment_softmax, weighted_mean


@dataclass(frozen=True)
class SetAbstractionConfig:
    """One PointNet++ level: ``centres`` farthest-point samples per cloud, each pooling
    at most ``max_neighbors`` points within ``radius`` metres through an MLP of widths
    ``channels``."""

    centres: int = 512
    radius: float = 0.04
    max_neighbors: int = 32
    channels: tuple[int, int] = (32, 64)

    def __post_init__(self) -> None:
        if self.centres < 1 or self.max_neighbors < 1 or self.radius <= 0:
            raise ValueError("a set abstraction needs centres >= 1, max_neighbors >= 1, radius > 0")


@dataclass(frozen=True)
class BaselineConfig:
    """Everything needed to build a :class:`PointNetPolicy` (``conf/model/pointnet2.yaml``)."""

    sa1: SetAbstractionConfig = field(default_factory=SetAbstractionConfig)
    sa2: SetAbstractionConfig = field(
        default_factory=lambda: SetAbstractionConfig(128, 0.12, 48, (64, 128))
    )
    global_channels: int = 256
    head_channels: int = 128
    direction: bool = False
    min_roi_points: int = 16  # the fewest points a cloud may have (the name is the contract's)
    preprocess: PreprocessConfig = field(default_factory=PreprocessConfig)

    policy_name = "pointnet2"  # the class it configures, in riemann.policy.POLICIES

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "model config") -> BaselineConfig:
        if not isinstance(data, dict):
            raise ValueError(f"{source}: expected a mapping, got {type(data).__name__}")
        return build_config(cls, data, source)


@dataclass
class BaselineOutput:
    """Predictions for a batch of B clouds, with the fields validation and figures read."""

    translation: torch.Tensor  # (B, 3)
    rotation: torch.Tensor  # (B, 3, 3)
    direction: torch.Tensor | None  # (B, 3) unit vectors, or None
    saliency_point: torch.Tensor  # (B, 3) the heat map's weighted mean of centres
    saliency_logits: torch.Tensor  # (C,) one per centre of ``points``
    points: PointBatch  # the first level's centres, over which the heat map lies

    @property
    def pose(self) -> torch.Tensor:
        return make_pose(self.rotation, self.translation)


def sample_centres(points: PointBatch, k: int) -> torch.Tensor:
    """Indices into ``points`` of ``k`` farthest-point samples per cloud (from point 0)."""
    xyz = points.xyz.detach().cpu().double().numpy()
    batch = points.batch.cpu().numpy()
    picked = []
    for cloud in range(points.num_clouds):
        idx = np.flatnonzero(batch == cloud)
        picked.append(idx[farthest_point_indices(xyz[idx], k)])
    return torch.from_numpy(np.concatenate(picked)).to(points.xyz.device)


def ball_edges(points: PointBatch, centres: torch.Tensor, radius: float, k: int) -> torch.Tensor:
    """``(2, E)`` edges point -> centre (index into ``centres``) for the ``k`` nearest
    points of the same cloud within ``radius`` of each centre; a centre is its own
    neighbour, so none is empty."""
    xyz = points.xyz.detach().cpu().double().numpy()
    batch = points.batch.cpu().numpy()
    c = centres.cpu().numpy()
    src, dst = [], []
    for cloud in range(points.num_clouds):
        idx = np.flatnonzero(batch == cloud)
        mine = np.flatnonzero(batch[c] == cloud)
        kk = min(k, len(idx))
        dist, nbr = cKDTree(xyz[idx]).query(xyz[c[mine]], k=kk, distance_upper_bound=radius)
        dist, nbr = dist.reshape(len(mine), kk), nbr.reshape(len(mine), kk)
        keep = np.isfinite(dist)
        src.append(idx[nbr[keep]])
        dst.append(np.broadcast_to(mine[:, None], nbr.shape)[keep])
    edges = np.stack([np.concatenate(src), np.concatenate(dst)])
    return torch.from_numpy(edges).to(points.xyz.device)


class SetAbstraction(nn.Module):
    """One PointNet++ level: centres and their pooled features."""

    def __init__(self, in_channels: int, config: SetAbstractionConfig):
        super().__init__()
        self.config = config
        self.conv = PointNetConv(
            MLP([in_channels + 3, *config.channels], norm="layer_norm"), add_self_loops=False
        )

    def forward(
        self, points: PointBatch, features: torch.Tensor
    ) -> tuple[PointBatch, torch.Tensor]:
        c = self.config
        centres = sample_centres(points, c.centres)
        edges = ball_edges(points, centres, c.radius, c.max_neighbors)
        out = self.conv((features, features[centres]), (points.xyz, points.xyz[centres]), edges)
        level = PointBatch(
            points.xyz[centres], points.rgb[centres], points.batch[centres], points.num_clouds
        )
        return level, out


def interpolate(coarse: PointBatch, features: torch.Tensor, fine: PointBatch) -> torch.Tensor:
    """PointNet++'s feature propagation: inverse-distance weights of the 3 nearest coarse
    points of the same cloud, for every fine point."""
    d = torch.cdist(fine.xyz, coarse.xyz)
    d = d.masked_fill(fine.batch[:, None] != coarse.batch[None, :], float("inf"))
    dist, nbr = d.topk(min(3, coarse.xyz.shape[0]), dim=1, largest=False)
    w = 1 / dist.clamp_min(1e-8)
    w = torch.where(torch.isfinite(dist), w, torch.zeros_like(w))
    w = w / w.sum(1, keepdim=True)
    return (w[..., None] * features[nbr]).sum(1)


def _orthonormal(six: torch.Tensor) -> torch.Tensor:
    """(B, 6) -> (B, 3, 3) rotations: Gram-Schmidt on two 3-vectors, columns x, y, z."""
    x = F.normalize(six[:, :3], dim=-1)
    y = F.normalize(six[:, 3:] - (x * six[:, 3:]).sum(-1, keepdim=True) * x, dim=-1)
    return torch.stack([x, y, torch.cross(x, y, dim=-1)], dim=-1)


class PointNetPolicy(ScenePolicy):
    """PointNet++ policy: a coloured scene cloud -> target pose, not equivariant.

    Answers the same contract as :class:`~riemann.policy.RiEMannPolicy`
    (:mod:`riemann.policy.contract`).
    """

    name = "pointnet2"
    config_class = BaselineConfig

    def __init__(self, config: BaselineConfig):
        super().__init__()
        self.config = config
        c = config
        self.sa1 = SetAbstraction(4, c.sa1)
        self.sa2 = SetAbstraction(c.sa1.channels[-1], c.sa2)
        self.global_mlp = MLP([c.sa2.channels[-1] + 3, c.global_channels], norm="layer_norm")
        local = c.sa1.channels[-1] + c.sa2.channels[-1] + c.global_channels
        self.heatmap = MLP([local, c.head_channels, 1], norm="layer_norm")
        self.pose_head = MLP(
            [local, c.head_channels, 3 + 6 + (3 if c.direction else 0)], norm="layer_norm"
        )
        last = self.pose_head.lins[-1]  # the offset starts at zero, the rotation anywhere
        with torch.no_grad():
            last.weight[:3].zero_()
            last.bias[:3].zero_()

    @classmethod
    def from_yaml(cls, path: str | Path, overrides: dict[str, Any] | None = None) -> PointNetPolicy:
        """Build an untrained baseline from a model YAML whose ``policy`` is ``pointnet2``."""
        path = resolve_config_path(path)
        data = deep_merge(yaml.safe_load(Path(path).read_text()) or {}, overrides or {})
        if data.pop("policy", cls.name) != cls.name:
            raise ValueError(f"{path}: policy must be {cls.name!r} for {cls.__name__}")
        return cls(BaselineConfig.from_dict(data, source=str(path)))

    # ------------------------------------------------------------------ inference
    def forward(
        self,
        xyz: torch.Tensor | list[torch.Tensor],
        rgb: torch.Tensor | list[torch.Tensor],
        mask: torch.Tensor | None = None,
    ) -> BaselineOutput:
        points = as_point_batch(xyz, rgb, mask, min_points=self.config.min_roi_points)
        ones = torch.ones_like(points.rgb[:, :1])
        level1, f1 = self.sa1(points, torch.cat([points.rgb, ones], -1))
        level2, f2 = self.sa2(level1, f1)
        B = points.num_clouds
        g = self.global_mlp(torch.cat([f2, level2.xyz], -1))
        g = torch.stack([g[level2.batch == b].max(0).values for b in range(B)])
        local = torch.cat([f1, interpolate(level2, f2, level1), g[level1.batch]], -1)
        logits = self.heatmap(local)[:, 0]
        w = segment_softmax(logits, level1.batch, B)
        point = weighted_mean(w, level1.xyz, level1.batch, B)
        out = self.pose_head(weighted_mean(w, local, level1.batch, B))
        direction = F.normalize(out[:, 9:12], dim=-1) if self.config.direction else None
        return BaselineOutput(
            translation=point + out[:, :3],
            rotation=_orthonormal(out[:, 3:9]),
            direction=direction,
            saliency_point=point,
            saliency_logits=logits,
            points=level1,
        )

    # ------------------------------------------------------------------ training
    def training_loss(
        self,
        batch: dict[str, Any],
        loss: LossConfig,
        position_only: bool = False,
        roi_jitter: float = 0.0,
        pool_jitter: float = 0.0,
    ) -> dict[str, torch.Tensor]:
        """``MSE(translation) + heatmap_weight * KL(heat map) + axis_weight * (MSE(R)
        [+ MSE(direction)])``; the orientation terms are dropped while ``position_only``.

        RiEMann's ROI and vector-field options have no meaning here and are refused,
        rather than ignored."""
        unused = {
            "roi_jitter": roi_jitter,
            "pool_jitter": pool_jitter,
            "loss.translation_heatmap_weight": loss.translation_heatmap_weight,
            "loss.axis_field_weight": loss.axis_field_weight,
        }
        set_ = [k for k, v in unused.items() if v]
        if set_:
            raise ValueError(f"the pointnet2 baseline has no ROI or vector fields: set {set_} to 0")
        out = self(batch["xyz"], batch["rgb"])
        pose = batch["pose"].to(out.translation.dtype)
        t, R = pose[:, :3, 3], pose[:, :3, :3]
        terms = {
            "translation": F.mse_loss(out.translation, t),
            "rotation": F.mse_loss(out.rotation, R),
        }
        total = terms["translation"]
        if loss.heatmap_weight > 0:
            terms["heatmap"] = gaussian_heatmap_divergence(
                out.points, out.saliency_logits, t, loss.heatmap_sigma
            )
            total = total + loss.heatmap_weight * terms["heatmap"]
        orientation = terms["rotation"]
        if out.direction is not None and "direction" in batch:
            terms["direction"] = F.mse_loss(
                out.direction, batch["direction"].to(out.direction.dtype)
            )
            orientation = orientation + terms["direction"]
        terms["total"] = total if position_only else total + loss.axis_weight * orientation
        return terms

    def parameter_groups(self) -> dict[str, list[nn.Parameter]]:
        """The encoder and heat map at ``lr_translation``, the pose head at
        ``lr_orientation``."""
        encoder = [self.sa1, self.sa2, self.global_mlp, self.heatmap]
        return {
            "translation": [p for m in encoder for p in m.parameters()],
            "orientation": list(self.pose_head.parameters()),
        }
