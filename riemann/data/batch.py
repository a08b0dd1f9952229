"""Clouds of different sizes as one flat batch (points concatenated, a cloud index each)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


def check_cloud(xyz, rgb, name: str, min_points: int = 1) -> None:
    """Raise ``ValueError`` naming ``name`` and the field if a cloud is malformed.

    ``xyz``: (N, 3) finite; ``rgb``: (N, 3) in [0, 1]; at least ``min_points`` points.
    """
    for field, arr in (("xyz", xyz), ("rgb", rgb)):
        shape = tuple(arr.shape)
        if len(shape) != 2 or shape[1] != 3:
            raise ValueError(f"{name}: {field} must have shape (N, 3), got {shape}")
    x = xyz if isinstance(xyz, torch.Tensor) else torch.as_tensor(np.asarray(xyz))
    c = rgb if isinstance(rgb, torch.Tensor) else torch.as_tensor(np.asarray(rgb))
    if x.shape[0] == 0:
        raise ValueError(f"{name}: xyz is an empty cloud (0 points)")
    if x.shape[0] < min_points:
        raise ValueError(
            f"{name}: xyz has {x.shape[0]} points, the configuration needs at least {min_points}"
        )
    if c.shape[0] != x.shape[0]:
        raise ValueError(f"{name}: rgb has {c.shape[0]} rows but xyz has {x.shape[0]}")
    if not torch.isfinite(x).all():
        raise ValueError(f"{name}: xyz contains NaN or infinite coordinates")
    if not torch.isfinite(c).all() or c.min() < 0 or c.max() > 1:
        raise ValueError(
            f"{name}: rgb must be finite and lie in [0, 1], got range "
            f"[{float(c.min()):.3g}, {float(c.max()):.3g}]"
        )


@dataclass
class PointBatch:
    """B clouds flattened: ``xyz`` (M, 3), ``rgb`` (M, 3), ``batch`` (M,) cloud index."""

    xyz: torch.Tensor
    rgb: torch.Tensor
    batch: torch.Tensor
    num_clouds: int


def as_point_batch(
    xyz: torch.Tensor | list[torch.Tensor],
    rgb: torch.Tensor | list[torch.Tensor],
    mask: torch.Tensor | None = None,
    min_points: int = 1,
) -> PointBatch:
    """Validate and flatten (B, N, 3) tensors (with optional (B, N) mask) or lists of clouds."""
    if isinstance(xyz, torch.Tensor) and xyz.ndim == 3:
        if not isinstance(rgb, torch.Tensor) or rgb.shape != xyz.shape:
            shape = tuple(rgb.shape) if isinstance(rgb, torch.Tensor) else type(rgb).__name__
            raise ValueError(f"rgb must have the shape of xyz {tuple(xyz.shape)}, got {shape}")
        if mask is None:
            mask = torch.ones(xyz.shape[:2], dtype=torch.bool, device=xyz.device)
        if mask.shape != xyz.shape[:2]:
            raise ValueError(
                f"mask must have shape {tuple(xyz.shape[:2])}, got {tuple(mask.shape)}"
            )
        xyz = [x[m] for x, m in zip(xyz, mask, strict=True)]
        rgb = [c[m] for c, m in zip(rgb, mask, strict=True)]
    elif isinstance(xyz, torch.Tensor):
        raise ValueError(
            f"xyz must be a (B, N, 3) tensor or a list of (N, 3), got {tuple(xyz.shape)}"
        )
    if len(xyz) != len(rgb) or len(xyz) == 0:
        raise ValueError(f"need as many rgb as xyz clouds (>= 1), got {len(xyz)} and {len(rgb)}")
    for i, (x, c) in enumerate(zip(xyz, rgb, strict=True)):
        check_cloud(x, c, f"cloud {i}", min_points)
    sizes = torch.tensor([len(x) for x in xyz], device=xyz[0].device)
    batch = torch.repeat_interleave(torch.arange(len(xyz), device=sizes.device), sizes)
    return PointBatch(torch.cat(list(xyz)), torch.cat(list(rgb)).to(xyz[0].dtype), batch, len(xyz))
