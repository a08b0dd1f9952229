"""Augmentations: the colour augmentations of paper appendix A.4, and random rigid motions
of a whole demonstration for the non-equivariant baseline (RiEMann needs none: it is
equivariant, so pose augmentation would teach it nothing)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.colors import hsv_to_rgb, rgb_to_hsv
from scipy.spatial.transform import Rotation


@dataclass(frozen=True)
class ColorAugmentation:
    """Jitter, drop-out and an HSV transform of per-point colours in [0, 1].

    ``jitter_std``: Gaussian noise on every channel; ``drop_fraction``: share of points
    whose colour is set to zero; ``hue``: largest hue shift (fraction of the colour
    circle); ``saturation`` and ``brightness``: largest scale factors (a factor f is drawn
    log-uniformly in [1/f, f]); ``hsv_probability``: how often the HSV transform applies.
    """

    jitter_std: float = 0.005
    drop_fraction: float = 0.3
    hue: float = 0.4
    saturation: float = 1.5
    brightness: float = 2.0
    hsv_probability: float = 0.5

    def __post_init__(self) -> None:
        for name in ("drop_fraction", "hsv_probability"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"color augmentation {name} must be in [0, 1]")
        if self.jitter_std < 0 or not 0 <= self.hue <= 0.5:
            raise ValueError("color augmentation needs jitter_std >= 0 and hue in [0, 0.5]")
        if self.saturation < 1 or self.brightness < 1:
            raise ValueError("color augmentation saturation and brightness factors must be >= 1")

    def __call__(self, rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        out = np.asarray(rgb, dtype=np.float64)
        if rng.random() < self.hsv_probability:
            hsv = rgb_to_hsv(np.clip(out, 0, 1))
            hsv[:, 0] = (hsv[:, 0] + rng.uniform(-self.hue, self.hue)) % 1.0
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
