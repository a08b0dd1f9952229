"""Augmentations: the colour augmentations of paper appendix A.4, random rigid motions of
a whole demonstration for the non-equivariant baseline (RiEMann needs none: it is
equivariant, so pose augmentation would teach it nothing), and two changes of a scene
that equivariance does not cover: random rotations of the target object alone on its
table, and clutter pasted onto the table."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from matplotlib.colors import hsv_to_rgb, rgb_to_hsv
from scipy.spatial import cKDTree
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
    object (pick, grasp). Heights are along the cloud's z axis (the world frame of
    :mod:`riemann.sim`).
    """

    probability: float = 0.5

    def __post_init__(self) -> None:
        if not 0 < self.probability <= 1:
            raise ValueError(f"target motion probability must be in (0, 1], got {self.probability}")

    def __call__(
        self, xyz: np.ndarray, mask: np.ndarray, pose: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        """The cloud ``xyz`` (N, 3) with its points ``mask`` moved, and the target ``pose``
        (4, 4) with them; both as given when not drawn."""
        if rng.random() >= self.probability or not mask.any():
            return xyz, pose
        target = xyz[mask]
        R = Rotation.random(random_state=rng).as_matrix()
        centre = target.mean(0)
        moved = (target - centre) @ R.T + centre
        shift = target[:, 2].min() - moved[:, 2].min()
        moved[:, 2] += shift
        g = np.eye(4)
        g[:3, :3], g[:3, 3] = R, centre - R @ centre + [0.0, 0.0, shift]
        out = xyz.copy()
        out[mask] = moved
        return out, g @ pose


CLUTTER_SHAPES = ("box", "cylinder", "sphere", "cone", "tube")


def clutter_mesh(shape: str, rng: np.random.Generator) -> trimesh.Trimesh:
    """A primitive of ``shape`` (:data:`CLUTTER_SHAPES`) 6-12 cm across and 4-15 cm high,
    standing on z = 0 and centred on the z axis."""
    r, h = rng.uniform(0.03, 0.06), rng.uniform(0.04, 0.15)
    if shape == "box":
        mesh = trimesh.creation.box(extents=(2 * r * rng.uniform(0.5, 1.0), 2 * r, h))
    elif shape == "cylinder":
        mesh = trimesh.creation.cylinder(radius=r, height=h)
    elif shape == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=r)
    elif shape == "cone":
        mesh = trimesh.creation.cone(radius=r, height=h)
    elif shape == "tube":
        mesh = trimesh.creation.annulus(r_min=r * rng.uniform(0.7, 0.9), r_max=r, height=h)
    else:
        raise ValueError(f"unknown clutter shape {shape!r}; expected one of {CLUTTER_SHAPES}")
    mesh.apply_translation([0.0, 0.0, -mesh.bounds[0, 2]])
    return mesh


@dataclass(frozen=True)
class ClutterPaste:
    """Primitive objects (boxes, cylinders, spheres, cones, tubes of random size and
    colour) pasted onto free, flat spots of the scene, in a share ``probability`` of the
    samples, ``count`` (least, most) of them.

    Ten demonstrations of an uncluttered table teach phi nothing about what is *not* the
    target, so a cup-like object elsewhere can draw its peak (setting DO). The shapes are
    generic primitives drawn here, not the benchmark's distractor set. A spot is a random
    cloud point around which every point within the object's footprint plus ``margin``
    lies within 5 mm of its height: free table, away from every object. The object's
    surface is sampled every ``spacing`` metres (the training clouds' voxel), without its
    bottom, which rests on the table. Heights are along the cloud's z axis.
    """

    probability: float = 0.5
    count: tuple[int, int] = (1, 4)
    spacing: float = 0.01
    margin: float = 0.04

    def __post_init__(self) -> None:
        low, high = self.count
        if not 0 < self.probability <= 1 or not 1 <= low <= high or self.spacing <= 0:
            raise ValueError(
                "clutter paste needs probability in (0, 1], 1 <= count[0] <= count[1] and "
                f"spacing > 0, got {self.probability}, {self.count}, {self.spacing}"
            )

    def __call__(
        self, xyz: np.ndarray, rgb: np.ndarray, mask: np.ndarray | None, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """The cloud with clutter points appended (``mask`` False on them); as given when
        not drawn or when no free spot is found."""
        if rng.random() >= self.probability:
            return xyz, rgb, mask
        xyz_out, rgb_out = [xyz], [rgb]
        for _ in range(int(rng.integers(self.count[0], self.count[1] + 1))):
            cloud = np.concatenate(xyz_out)
            mesh = clutter_mesh(CLUTTER_SHAPES[int(rng.integers(len(CLUTTER_SHAPES)))], rng)
            spot = self._free_spot(
                cloud, float(np.linalg.norm(mesh.vertices[:, :2], axis=1).max()), rng
            )
            if spot is None:
                continue
            points = (
                self._surface(mesh, rng)
                @ Rotation.from_euler("z", rng.uniform(0, 2 * np.pi)).as_matrix().T
            )
            xyz_out.append((points + spot).astype(xyz.dtype))
            rgb_out.append(np.tile(rng.uniform(0.1, 0.95, 3), (len(points), 1)).astype(rgb.dtype))
        added = sum(len(x) for x in xyz_out[1:])
        if mask is not None:
            mask = np.concatenate([mask, np.zeros(added, dtype=bool)])
        return np.concatenate(xyz_out), np.concatenate(rgb_out), mask

    def _free_spot(
        self, xyz: np.ndarray, radius: float, rng: np.random.Generator, tries: int = 30
    ) -> np.ndarray | None:
        """A cloud point with free, flat ground ``radius + margin`` around it, or None."""
        tree = cKDTree(xyz[:, :2])
        for i in rng.integers(len(xyz), size=tries):
            near = tree.query_ball_point(xyz[i, :2], radius + self.margin)
            if len(near) > 1 and np.abs(xyz[near, 2] - xyz[i, 2]).max() < 0.005:
                return xyz[i]
        return None

    def _surface(self, mesh: trimesh.Trimesh, rng: np.random.Generator) -> np.ndarray:
        """Points every ``spacing`` metres over the faces that do not face down."""
        up = mesh.face_normals[:, 2] > -0.5
        area = float(mesh.area_faces[up].sum())
        count = max(1, int(np.ceil(area / self.spacing**2)))
        points, _ = trimesh.sample.sample_surface(
            mesh, count, face_weight=mesh.area_faces * up, seed=rng
        )
        return points
