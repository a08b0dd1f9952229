"""Demonstrations as a Lightning DataModule: split by episode, cropped and voxelised once,
re-sampled and colour-augmented per sample, batched as lists of clouds of different sizes."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from functools import partial
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
from scipy.spatial.transform import Rotation
from torch.utils.data import DataLoader, Dataset

from riemann.data.augment import ColorAugmentation, LocalThinning, PoseAugmentation, TargetMotion
from riemann.data.demo import Demo, demo_dir, list_demos, read_demo
from riemann.data.pointcloud import (
    PreprocessConfig,
    preprocess_cloud,
    sample_indices,
    voxel_downsample,
)
from riemann.data.synthetic import STAGE, TASK, write_synthetic_demos


@dataclass
class Sample:
    xyz: np.ndarray
    rgb: np.ndarray
    pose: np.ndarray
    direction: np.ndarray | None
    target_mask: np.ndarray | None = None


def _masked(
    step: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]],
    xyz: np.ndarray,
    rgb: np.ndarray,
    mask: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """``step`` (points and features in, fewer out) with the target mask riding along as a
    fourth channel: a voxel is the target's when most of its points are."""
    if mask is None:
        return (*step(xyz, rgb), None)
    xyz, features = step(xyz, np.c_[rgb, mask.astype(rgb.dtype)])
    return xyz, features[:, :3], features[:, 3] > 0.5


def _preprocessed(demo: Demo, config: PreprocessConfig) -> Sample:
    """``demo`` cropped and voxelised by ``config``, its target mask with it."""
    step = partial(preprocess_cloud, config=config)
    xyz, rgb, mask = _masked(step, demo.xyz, demo.rgb, demo.target_mask)
    return Sample(xyz, rgb, demo.pose, demo.direction, mask)


def _regridded(s: Sample, voxel_size: float, rng: np.random.Generator) -> Sample:
    """``s`` (cropped, not voxelised) on a voxel grid laid in a random frame (a random
    rotation and an offset within one cell), back in the world frame."""
    R = Rotation.random(random_state=rng).as_matrix()
    offset = rng.uniform(0.0, voxel_size, 3)
    step = partial(voxel_downsample, voxel_size=voxel_size)
    xyz, rgb, mask = _masked(step, s.xyz @ R.T + offset, s.rgb, s.target_mask)
    return replace(s, xyz=(xyz - offset) @ R, rgb=rgb, target_mask=mask)


class DemoDataset(Dataset):
    """Pre-processed demonstrations in memory, augmented when ``augment`` is given.

    Without augmentation the whole pre-processing runs once, as at inference (a validation
    sample is the same at every epoch). With it, crop and voxel grid run once and the
    spacing and the point budget per sample, from a random start
    (:func:`~riemann.data.pointcloud.sample_indices`), so that a stored cloud denser than
    the sample gives a new sample of the same surfaces at every step. An
    equivariant network cannot overfit the pose of 10 demos, but it can overfit their
    sampling: this is the augmentation that matters for geometry, colour the other. A
    ``pose`` augmentation (the non-equivariant baseline) also moves each sample by a random
    rigid motion: cloud, target pose and direction together; a ``target`` motion turns the
    target object's points and the target pose alone (:class:`TargetMotion`); ``thinning``
    drops random points near the target before the spacing and the budget
    (:class:`LocalThinning`). ``random_grid`` lays the voxel grid in a random frame for
    every sample: the grid is the one step of the pre-processing that a turn of the scene
    changes (the points it averages), and a stage that keeps every voxel (no point budget)
    otherwise sees one discretisation of each demo in every epoch and can learn it: the
    plane place trained so read 1 of 40 turned held-out T shelves the wrong way round, and
    none with it (``docs/recipes.md``, ``python -m riemann.bench.rigid``).
    """

    def __init__(
        self,
        demos: list[Demo],
        preprocess: PreprocessConfig,
        augment: ColorAugmentation | None,
        pose: PoseAugmentation | None = None,
        target: TargetMotion | None = None,
        thinning: LocalThinning | None = None,
        random_grid: bool = False,
    ):
        self.preprocess = preprocess
        self.regrid_voxel = preprocess.voxel_size if random_grid else None
        if random_grid and (augment is None or self.regrid_voxel is None):
            raise ValueError("random_grid needs augmentation on and a preprocess.voxel_size")
        if augment is not None:
            preprocess = replace(preprocess, spacing=None, max_points=None)
        if self.regrid_voxel is not None:
            preprocess = replace(preprocess, voxel_size=None)
        self.samples = [_preprocessed(d, preprocess) for d in demos]
        self.augment, self.pose_augmentation, self.target_motion = augment, pose, target
        self.thinning = thinning

    def __len__(self) -> int:
        return len(self.samples)

    def __getitem__(self, i: int) -> dict[str, Any]:
        s = self.samples[i]
        # Drawn from torch's generator, which Lightning seeds (per worker, too).
        rng = None if self.augment is None else np.random.default_rng(int(torch.randint(2**31, ())))
        if self.regrid_voxel is not None:
            s = _regridded(s, self.regrid_voxel, rng)
        xyz, rgb, mask = s.xyz, s.rgb, s.target_mask
        pose, direction = s.pose, s.direction
        if rng is not None:
            if self.target_motion is not None:
                xyz, g = self.target_motion(xyz, mask, rng)
                pose = g @ pose
                direction = None if direction is None else g[:3, :3] @ direction
            keep = np.arange(len(xyz))
            if self.thinning is not None:
                keep = np.flatnonzero(self.thinning(xyz, pose[:3, 3], rng))
            keep = keep[sample_indices(xyz[keep], self.preprocess, rng)]
            xyz, rgb, mask = xyz[keep], rgb[keep], None if mask is None else mask[keep]
            rgb = self.augment(rgb, rng, mask)
            if self.pose_augmentation is not None:
                g = self.pose_augmentation.draw(xyz, rng)
                xyz, pose = xyz @ g[:3, :3].T + g[:3, 3], g @ pose
                direction = None if direction is None else g[:3, :3] @ direction
        item = {
            "xyz": torch.as_tensor(xyz, dtype=torch.float32),
            "rgb": torch.as_tensor(rgb, dtype=torch.float32),
            "pose": torch.as_tensor(pose, dtype=torch.float64),
        }
        if direction is not None:
            item["direction"] = torch.as_tensor(direction, dtype=torch.float64)
        return item


def collate_clouds(items: list[dict[str, Any]]) -> dict[str, Any]:
    """Clouds stay a list (sizes differ); poses and directions are stacked."""
    batch = {
        "xyz": [it["xyz"] for it in items],
        "rgb": [it["rgb"] for it in items],
        "pose": torch.stack([it["pose"] for it in items]),
    }
    if all("direction" in it for it in items):
        batch["direction"] = torch.stack([it["direction"] for it in items])
    return batch


class RiEMannDataModule(L.LightningDataModule):
    """Demos of one task stage from ``<root>/<task>/<stage>/<setting>/``.

    Validation episodes are the last ``val_fraction`` of the files (whole episodes, never
    split), or every file of ``val_setting`` when given. With no files yet, demos are
    generated first, so training runs out of the box: ``simulated_episodes > 0`` runs the
    simulator's expert (:mod:`riemann.sim.recording`, seeds 0..n-1, in ``setting`` and, for
    validation, ``val_setting``), ``synthetic_episodes > 0`` writes the synthetic fixture.
    ``augment`` turns the colour augmentation on, ``color_augmentation`` sets it (None:
    :class:`~riemann.data.augment.ColorAugmentation`'s defaults); with ``augment``,
    ``pose_augmentation`` also moves every training sample by a random rigid motion (the
    baseline's recipe; None, the default, leaves poses as demonstrated),
    ``target_motion`` turns the target object alone (:class:`~riemann.data.augment.TargetMotion`)
    and ``local_thinning`` drops points near the target
    (:class:`~riemann.data.augment.LocalThinning`); ``random_grid`` voxelises every
    training sample on a grid in a random frame (:class:`DemoDataset`).
    """

    def __init__(
        self,
        root: str = "data",
        task: str = TASK,
        stage: str = STAGE,
        setting: str = "T",
        val_setting: str | None = None,
        episodes: int | None = None,
        val_episodes: int | None = None,
        val_fraction: float = 0.2,
        batch_size: int = 2,
        num_workers: int = 0,
        augment: bool = True,
        color_augmentation: ColorAugmentation | None = None,
        pose_augmentation: PoseAugmentation | None = None,
        target_motion: TargetMotion | None = None,
        local_thinning: LocalThinning | None = None,
        random_grid: bool = False,
        synthetic_episodes: int = 0,
        simulated_episodes: int = 0,
        preprocess: dict[str, Any] | None = None,
    ):
        super().__init__()
        if not 0 <= val_fraction < 1:
            raise ValueError(f"val_fraction must be in [0, 1), got {val_fraction}")
        self.color_augmentation, self.pose_augmentation = color_augmentation, pose_augmentation
        self.target_motion, self.local_thinning = target_motion, local_thinning
        augmentations = [
            "color_augmentation",
            "pose_augmentation",
            "target_motion",
            "local_thinning",
        ]
        self.save_hyperparameters(ignore=augmentations)
        self.hparams["color_augmentation"] = asdict(color_augmentation or ColorAugmentation())
        self.hparams["pose_augmentation"] = pose_augmentation and asdict(pose_augmentation)
        self.hparams["target_motion"] = target_motion and asdict(target_motion)
        self.hparams["local_thinning"] = local_thinning and asdict(local_thinning)
        self.preprocess = PreprocessConfig(
            **{k: tuple(v) if isinstance(v, list) else v for k, v in (preprocess or {}).items()}
        )

    def _directory(self, setting: str) -> Path:
        h = self.hparams
        return demo_dir(h.root, h.task, h.stage, setting)

    def prepare_data(self) -> None:
        h = self.hparams
        directory = self._directory(h.setting)
        if h.simulated_episodes > 0:
            from riemann.sim.recording import generate  # the simulator, only when asked for

            wanted = {h.setting: h.simulated_episodes}
            if h.val_setting is not None:
                wanted.setdefault(h.val_setting, h.val_episodes or h.simulated_episodes)
            for setting, n in wanted.items():  # the episodes already written are kept
                generate(h.task, setting, n, 0, Path(h.root), skip_existing=True)
        if h.synthetic_episodes > 0 and not any(directory.glob("*.npz")):
            if h.task != TASK:
                raise ValueError(f"synthetic demos exist for task {TASK!r} only, not {h.task!r}")
            write_synthetic_demos(directory, range(h.synthetic_episodes), rotation="z90")

    def setup(self, stage: str | None = None) -> None:
        h = self.hparams
        files = list_demos(self._directory(h.setting))
        if h.val_setting is not None:
            train_files, val_files = files, list_demos(self._directory(h.val_setting))
        else:
            n_val = max(1, round(h.val_fraction * len(files))) if h.val_fraction > 0 else 0
            if n_val >= len(files):
                raise ValueError(
                    f"{self._directory(h.setting)}: {len(files)} episode(s) are "
                    "too few to hold out a validation split"
                )
            train_files, val_files = files[: len(files) - n_val], files[len(files) - n_val :]
        if h.episodes is not None:
            train_files = train_files[: h.episodes]
        if h.val_episodes is not None:
            val_files = val_files[: h.val_episodes]
        aug = (self.color_augmentation or ColorAugmentation()) if h.augment else None
        train_demos = [read_demo(f) for f in train_files]
        target = self.target_motion if h.augment else None
        needs_mask = []  # the options that read the target's points
        if aug is not None and aug.target_hue > 0:
            needs_mask.append("data.color_augmentation.target_hue")
        if target is not None:
            needs_mask.append("data.target_motion")
        missing = [
            f for f, d in zip(train_files, train_demos, strict=True) if d.target_mask is None
        ]
        if needs_mask and missing:
            raise ValueError(
                f"{missing[0]}: no target_mask, which {' and '.join(needs_mask)} need(s) "
                "(riemann.demos writes it: make the demos again)"
            )
        self.train_files, self.train_demos = train_files, train_demos  # as recorded
        self.train_seeds = [d.meta["seed"] for d in train_demos if "seed" in d.meta]
        pose = self.pose_augmentation if h.augment else None
        thinning = self.local_thinning if h.augment else None
        self.train_set = DemoDataset(
            train_demos, self.preprocess, aug, pose, target, thinning, h.random_grid and h.augment
        )
        self.val_set = DemoDataset([read_demo(f) for f in val_files], self.preprocess, None)

    def train_dataloader(self) -> DataLoader:
        return DataLoader(
            self.train_set,
            batch_size=self.hparams.batch_size,
            shuffle=True,
            num_workers=self.hparams.num_workers,
            collate_fn=collate_clouds,
        )

    def val_dataloader(self) -> DataLoader:
        return DataLoader(
            self.val_set,
            batch_size=self.hparams.batch_size,
            shuffle=False,
            num_workers=self.hparams.num_workers,
            collate_fn=collate_clouds,
        )
