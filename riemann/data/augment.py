"""Augmentations: the colour augmentations of paper appendix A.4, random rigid motions of
a whole demonstration for the non-equivariant baseline (RiEMann needs none: it is
equivariant, so pose augmentation would teach it nothing), random rotations of the
target object alone on its table (which equivariance does not cover) and random local
thinning of the cloud (which equivariance does not cover either)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.colors import hsv_to_rgb, rgb_to_hsv
from scipy.spatial.transform import Rotation


def shift_hue(rgb: np.ndarray, shift: float) -> np.ndarray:
    """``rgb`` (N, 3) in [0, 1] turned by ``shift`` (a fraction of the colour circle)."""
    hsv = rgb_to_hsv(np.clip(rgb, 0, 1))
    hsv[:, 0] = (hsv[:, 0] + shift) % 1.0
    return hsv_to_rgb(hsv)


@dataclass(frozen=True)
class ColorAugmentation:
    """Jitter, drop-out and an HSV transform of per-point colours in [0, 1].

    ``jitter_std``: Gaussian noise on every channel; ``drop_fraction``: share of points
    whose colour is set to zero; ``hue``: largest hue shift (fraction of the colour
    circle); ``saturation`` and ``brightness``: largest scale factors (a factor f is drawn
    log-uniformly in [1/f, f]); ``hsv_probability``: how often the HSV transform applies.
    ``target_hue``: largest hue shift of the target object's points alone, drawn for every
    sample (0: off; needs demos with a ``target_mask``). The scene-wide shift keeps the
    object's colour against the table's, so a network can find the object by its colour
    alone and miss a new instance of another colour; this one makes the colour say nothing.
    """

    jitter_std: float = 0.005
    drop_fraction: float = 0.3
    hue: float = 0.4
    saturation: float = 1.5
    brightness: float = 2.0
    hsv_probability: float = 0.5
    target_hue: float = 0.0

    def __post_init__(self) -> None:
        for name in ("drop_fraction", "hsv_probability"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"color augmentation {name} must be in [0, 1]")
        if self.jitter_std < 0 or not 0 <= self.hue <= 0.5 or not 0 <= self.target_hue <= 0.5:
            raise ValueError(
                "color augmentation needs jitter_std >= 0 and hue and target_hue in [0, 0.5]"
            )
        if self.saturation < 1 or self.brightness < 1:
            raise ValueError("color augmentation saturation and brightness factors must be >= 1")

    def __call__(
        self, rgb: np.ndarray, rng: np.random.Generator, target_mask: np.ndarray | None = None
    ) -> np.ndarray:
        out = np.asarray(rgb, dtype=np.float64)
        if self.target_hue > 0:
            if target_mask is None:
                raise ValueError("target_hue needs the target object's points (target_mask)")
            out = out.copy()
            out[target_mask] = shift_hue(out[target_mask], rng.uniform(-1, 1) * self.target_hue)
        if rng.random() < self.hsv_probability:
            hsv = rgb_to_hsv(shift_hue(out, rng.uniform(-self.hue, self.hue)))
            hsv[:, 1] *= np.exp(rng.uniform(-np.log(self.saturation), np.log(self.saturation)))
            hsv[:, 2] *= np.exp(rng.uniform(-np.log(self.brightness), np.log(self.brightness)))
            out = hsv_to_rgb(np.clip(hsv, 0, 1))
        out = out + rng.normal(0, self.jitter_std, size=out.shape)
        out[rng.random(len(out)) < self.drop_fraction] = 0
        return np.clip(out, 0, 1).astype(np.float32)


@dataclass(frozen=True)
class PoseAugmentation:
    """A random rigid motion g of a whole demonstration: cloud, target pose and direction.

    The rotation is uniform on SO(3) (``max_angle_deg`` 180) or about a uniform axis by
    at most ``max_angle_deg``, about the cloud's centroid (near the table's centre, so
    that a yaw carries the objects to other places on the table); the translation is
    uniform in a cube of half-side ``max_shift`` metres. The paper's baselines are
    trained with such augmentation (PerAct with augmentation).
    """

    max_angle_deg: float = 180.0
    max_shift: float = 0.1

    def __post_init__(self) -> None:
        if not 0 <= self.max_angle_deg <= 180 or self.max_shift < 0:
            raise ValueError("pose augmentation needs max_angle_deg in [0, 180], max_shift >= 0")

    def draw(self, xyz: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """A motion g (4, 4) for the cloud ``xyz`` (N, 3)."""
        if self.max_angle_deg == 180:
            R = Rotation.random(random_state=rng).as_matrix()
        else:
            axis = rng.normal(size=3)
            angle = np.deg2rad(rng.uniform(0, self.max_angle_deg))
            R = Rotation.from_rotvec(angle * axis / np.linalg.norm(axis)).as_matrix()
        centre = xyz.mean(0)
        g = np.eye(4)
        g[:3, :3] = R
        g[:3, 3] = centre - R @ centre + rng.uniform(-self.max_shift, self.max_shift, 3)
        return g


@dataclass(frozen=True)
class TargetMotion:
    """A random rotation of the target object's points alone (and of the target pose with
    them), about their centroid, the object then set down at the height of its lowest
    point before; the rest of the scene stays.

    Equivariance covers a rigid motion of the whole scene; a mug tipped over on a level
    table is a motion of the mug against the table, which 10 upright demos never show
    (setting NP). Applied to a sample with ``probability``; the rotation is uniform on
    SO(3). Needs demos with a ``target_mask`` and a stage whose target moves with the
    object (pick, grasp, turn: its direction turns too). Heights are along the cloud's z
    axis (the world frame of :mod:`riemann.sim`).
    """

    probability: float = 0.5

    def __post_init__(self) -> None:
        if not 0 < self.probability <= 1:
            raise ValueError(f"target motion probability must be in (0, 1], got {self.probability}")

    def __call__(
        self, xyz: np.ndarray, mask: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        """The cloud ``xyz`` (N, 3) with its points ``mask`` moved, and the motion (4, 4)
        that moved them, for the target pose and direction; the identity when not drawn."""
        if rng.random() >= self.probability or not mask.any():
            return xyz, np.eye(4)
        target = xyz[mask]
        centre = target.mean(0)
        g = np.eye(4)
        g[:3, :3] = Rotation.random(random_state=rng).as_matrix()
        g[:3, 3] = centre - g[:3, :3] @ centre
        g[2, 3] += target[:, 2].min() - (target @ g[:3, :3].T + g[:3, 3])[:, 2].min()
        out = xyz.copy()
        out[mask] = target @ g[:3, :3].T + g[:3, 3]
        return out, g


@dataclass(frozen=True)
class LocalThinning:
    """Random points dropped from a ball near the target, so that density tells no part of
    the scene from another.

    The cameras sample an object's parts more or less densely depending on where it stands
    and which way it faces; a network trained on 10 demos in one region learns the density
    along with the shape. On the mug place, phi picked whichever of two pegs had more
    points: the rack's top thinned to 60-80 % of its points in T scenes sent it to the
    middle peg 15 cm below, as in the NP scenes where the rack stands on another part of
    the table. Applied to a sample with ``probability``: a ball of radius drawn in
    [``min_radius``, ``max_radius``] m, centred on a cloud point within ``reach`` m of the
    target position, keeps each of its points with a probability drawn in
    [``min_keep``, 1].
    """

    probability: float = 1.0
    min_radius: float = 0.04
    max_radius: float = 0.15
    min_keep: float = 0.2
    reach: float = 0.25

    def __post_init__(self) -> None:
        if not 0 < self.probability <= 1:
            raise ValueError(
                f"local thinning probability must be in (0, 1], got {self.probability}"
            )
        if not 0 < self.min_radius <= self.max_radius or self.reach <= 0:
            raise ValueError("local thinning needs 0 < min_radius <= max_radius and reach > 0")
        if not 0 <= self.min_keep <= 1:
            raise ValueError(f"local thinning min_keep must be in [0, 1], got {self.min_keep}")

    def __call__(self, xyz: np.ndarray, target: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """(N,) bool: the points of ``xyz`` (N, 3) kept, for a target position ``target`` (3,)."""
        keep = np.ones(len(xyz), dtype=bool)
        if rng.random() >= self.probability:
            return keep
        near = np.flatnonzero(np.linalg.norm(xyz - target, axis=1) <= self.reach)
        if not len(near):
            return keep
        centre = xyz[rng.choice(near)]
        radius = rng.uniform(self.min_radius, self.max_radius)
        inside = np.linalg.norm(xyz - centre, axis=1) <= radius
        keep[inside] = rng.random(int(inside.sum())) < rng.uniform(self.min_keep, 1.0)
        return keep
