"""Refine a predicted pose by registering the scene near it onto the demonstrations'.

Why: the networks' poses are biased where the cameras show an object from sides the
demonstrations never did (a mug tipped over, setting NP). The demonstrations, each put in
the frame of its target pose, are a template of what the scene looks like around a
correct target; point-to-plane ICP of the observed points near the predicted pose, in the
predicted frame, onto that template gives the correction. What it measured, stage by
stage: ``docs/registration.md``.

The refined pose keeps the network's depth along its approach axis (its z): a new
instance registers by its whole body, and a mug taller or shorter than the demos' would
put the registered rim grasp above or below the rim, where the network's heat map finds
the rim itself. A stage that starts with the object in the hand (a place) takes the
registered depth too (``keep_depth=False``): its template is the receiver, the same rack
or shelf in every scene, and how the hand holds the object is :func:`in_hand`'s to
correct (:meth:`RegistrationTemplate.refine_hold`).

Both sides are taken in a target frame, so the refinement is SE(3)-equivariant like the
network, and it needs no segmentation: the dominant plane near the target (the table) is
dropped from both, since where the table lies against the object is what changes between
poses. A correction larger than :data:`MAX_ANGLE_DEG` or :data:`MAX_DISTANCE`, or one
that fits too few points, is not trusted and the prediction is kept: ICP only mends a
prediction that is already near (a heat map on the wrong peg stays wrong). With several
readings of the scene (turns, or phi's modes), each one's pose is refined and the share
of points it fits decides between them (:meth:`RegistrationTemplate.refine_turns`).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import partial

import numpy as np
import open3d as o3d
import torch
from scipy.spatial.transform import Rotation

from riemann.data.demo import Demo
from riemann.data.pointcloud import voxel_downsample
from riemann.policy.turns import agreement, mean_pose

VOXEL = 0.004  # metres: both sides are thinned to this grid
PLANE_DISTANCE = 0.008  # metres from the dominant plane that count as on it
PLANE_SHARE = 0.25  # the plane is dropped only when it holds this share of the points
PLANE_DRAWS = 300  # RANSAC's planes tried
SCHEDULE = (0.03, 0.015, 0.007)  # ICP correspondence distances, coarse to fine
MIN_FITNESS = 0.5  # share of the observed points with a template point within reach
MAX_ANGLE_DEG = 40.0
MAX_DISTANCE = 0.03
HELD_MAX_ANGLE_DEG = 60.0  # an object turns further in the hand than a network errs
HOLD_TURN_DEG = 30.0  # the turned holds tried about the hand's approach axis
HOLD_MARGIN = 0.01  # share of the points a turned hold must fit more of than the demos'
HOLD_COARSE_VOXEL = 0.008  # metres: the grid the turned holds are first registered on
HOLD_COARSE_ITERATIONS = 15
CHECKPOINT_KEY = "registration_template"
# 4: the hold is searched among turns about the hand's approach axis (refine_hold);
# 3: a stage that starts with the object in the hand takes the registered depth too
# (ScenePolicy.predict); 2: several turns' poses are each refined and the best-fitting
# reading kept (refine_turns); 1 refined the turns' average. Evaluation logs of another
# version do not resume.
VERSION = 4
HELD_KEY = "held_template"


def dominant_plane(points: np.ndarray, iterations: int = PLANE_DRAWS) -> np.ndarray:
    """(N,) bool: the points within :data:`PLANE_DISTANCE` of the plane through three of
    them that the most points lie near (RANSAC), refitted to those points. The draws are
    of indices from a fixed seed, so the same points give the same plane in any frame
    (open3d's ``segment_plane`` draws in parallel threads and varies between calls)."""
    draws = np.random.default_rng(0).integers(len(points), size=(iterations, 3))
    a, b, c = points[draws[:, 0]], points[draws[:, 1]], points[draws[:, 2]]
    normals = np.cross(b - a, c - a)
    length = np.linalg.norm(normals, axis=1)
    normals = normals / np.maximum(length, 1e-12)[:, None]
    distance = np.abs(np.einsum("nk,dk->nd", points, normals) - np.sum(normals * a, axis=1))
    counts = np.where(length > 1e-9, (distance < PLANE_DISTANCE).sum(0), 0)
    if counts.max() < 3:  # every draw degenerate (collinear points): no plane
        return np.zeros(len(points), dtype=bool)
    inliers = points[distance[:, int(np.argmax(counts))] < PLANE_DISTANCE]
    centre = inliers.mean(0)  # the best draw refitted to its points by least squares
    normal = np.linalg.svd(inliers - centre, full_matrices=False)[2][-1]
    return np.abs((points - centre) @ normal) < PLANE_DISTANCE


def local_points(
    xyz: np.ndarray, pose: np.ndarray, centre: np.ndarray, radius: float
) -> np.ndarray:
    """The points of ``xyz`` within ``radius`` of ``centre`` (in the frame of ``pose``),
    in that frame, on a :data:`VOXEL` grid, without their dominant plane."""
    local = (np.asarray(xyz, dtype=np.float64) - pose[:3, 3]) @ pose[:3, :3]
    local = local[np.linalg.norm(local - centre, axis=1) < radius]
    points = voxel_downsample(local, local, VOXEL)[0]
    if len(points) < 3:
        return points
    on_plane = dominant_plane(points)
    return points[~on_plane] if on_plane.sum() >= PLANE_SHARE * len(points) else points


@dataclass
class Refinement:
    """The refined ``pose`` and what the registration found: the share of observed
    points it fitted, the correction's angle and distance, and whether it was taken."""

    pose: np.ndarray
    fitness: float
    angle_deg: float
    distance: float
    accepted: bool


@dataclass
class RegistrationTemplate:
    """The demonstrations near their targets, in the target frame: (M, 3) ``points``
    within ``radius`` of ``centre`` (the target's origin, or a network's anchor)."""

    points: np.ndarray
    centre: np.ndarray
    radius: float
    _target: o3d.geometry.PointCloud | None = field(default=None, repr=False, compare=False)

    @classmethod
    def from_demos(
        cls,
        clouds: Sequence[np.ndarray],
        poses: Sequence[np.ndarray],
        radius: float,
        centre: np.ndarray | None = None,
    ) -> RegistrationTemplate:
        """The union of each demo's :func:`local_points` around its target pose."""
        centre = np.zeros(3) if centre is None else np.asarray(centre, dtype=np.float64)
        parts = [
            local_points(x, np.asarray(p), centre, radius)
            for x, p in zip(clouds, poses, strict=True)
        ]
        union = np.concatenate(parts)
        return cls(voxel_downsample(union, union, VOXEL)[0], centre, float(radius))

    def target(self) -> o3d.geometry.PointCloud:
        """The template as open3d's ICP target, with normals (made once)."""
        if self._target is None:
            cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(self.points))
            cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=0.02, max_nn=30))
            self._target = cloud
        return self._target

    def refine(
        self,
        xyz: np.ndarray,
        pose: np.ndarray,
        max_angle_deg: float = MAX_ANGLE_DEG,
        keep_depth: bool = True,
    ) -> Refinement:
        """``pose`` corrected by registering the scene ``xyz`` near it onto the template;
        the prediction itself when the correction is not trusted, and with ``keep_depth``
        the network's depth along the approach (see the module)."""
        pose = np.asarray(pose, dtype=np.float64)
        source = self._observed(xyz, pose)
        if source is None:
            return Refinement(pose, 0.0, 0.0, 0.0, False)
        delta, fitness = self._register(source, np.eye(4))
        return self._corrected(pose, delta, fitness, max_angle_deg, MAX_DISTANCE, keep_depth)

    def refine_hold(self, xyz: np.ndarray, tcp: np.ndarray) -> Refinement:
        """Where the hand at ``tcp`` would be if it held the object (this held template)
        as the demonstrations did: registered from their hold, and from that hold turned
        about the hand's approach axis (:data:`HOLD_TURN_DEG` apart), the turned one kept
        where it fits :data:`HOLD_MARGIN` more of the observed points.

        A parallel-jaw grasp on a round rim can close anywhere along it: after a pick
        that read a tipped mug's handle on the wrong side, the mug hung 44-132 degrees
        about the approach axis from the demos' hold, where ICP from their hold stays
        with the body, which fits either way (20 NP places on development seeds: 9 such
        holds, 8 found by the turned starts, none of the others moved)."""
        tcp = np.asarray(tcp, dtype=np.float64)
        source = self._observed(xyz, tcp)
        if source is None:
            return Refinement(tcp, 0.0, 0.0, 0.0, False)
        delta, fitness = self._register(source, np.eye(4))
        if fitness + HOLD_MARGIN <= 1.0:  # else no turned hold could fit enough more
            turned, turned_fitness = self._turned_hold(source)
            if turned_fitness >= fitness + HOLD_MARGIN:  # any angle; the object stays in reach
                return self._corrected(tcp, turned, turned_fitness, 180.0, self.radius, True)
        return self._corrected(tcp, delta, fitness, HELD_MAX_ANGLE_DEG, MAX_DISTANCE, True)

    def _observed(self, xyz: np.ndarray, pose: np.ndarray) -> o3d.geometry.PointCloud | None:
        """The scene near ``pose`` in its frame (:func:`local_points`), None if too few."""
        observed = local_points(xyz, pose, self.centre, self.radius)
        if len(observed) < 10 or len(self.points) < 10:
            return None
        return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(observed))

    def _register(
        self,
        source: o3d.geometry.PointCloud,
        start: np.ndarray,
        schedule: Sequence[float] = SCHEDULE,
        iterations: int = 50,
    ) -> tuple[np.ndarray, float]:
        """Point-to-plane ICP of ``source`` onto the template from ``start``, through the
        correspondence distances of ``schedule``: the transform and its fitness."""
        delta, fitness = start, 0.0
        reg = o3d.pipelines.registration
        for distance in schedule:
            result = reg.registration_icp(
                source,
                self.target(),
                distance,
                delta,
                reg.TransformationEstimationPointToPlane(reg.TukeyLoss(k=distance)),
                reg.ICPConvergenceCriteria(max_iteration=iterations),
            )
            delta, fitness = np.asarray(result.transformation), float(result.fitness)
        return delta, fitness

    def _turned_hold(self, source: o3d.geometry.PointCloud) -> tuple[np.ndarray, float]:
        """The best of the holds turned about the approach axis (through the template's
        centroid): each start registered coarsely on a coarser grid, the best-fitting
        one then in full."""
        coarse = source.voxel_down_sample(HOLD_COARSE_VOXEL)
        centroid = self.points.mean(0)
        best, best_fitness = np.eye(4), -1.0
        for angle in np.arange(HOLD_TURN_DEG, 360.0 - 1e-6, HOLD_TURN_DEG):
            start = np.eye(4)
            start[:3, :3] = Rotation.from_euler("z", angle, degrees=True).as_matrix()
            start[:3, 3] = centroid - start[:3, :3] @ centroid
            delta, fitness = self._register(coarse, start, SCHEDULE[:2], HOLD_COARSE_ITERATIONS)
            if fitness > best_fitness:
                best, best_fitness = delta, fitness
        return self._register(source, best)

    def _corrected(
        self,
        pose: np.ndarray,
        delta: np.ndarray,
        fitness: float,
        max_angle_deg: float,
        max_distance: float,
        keep_depth: bool,
    ) -> Refinement:
        """``pose`` moved by the registration ``delta`` (observed points in the predicted
        frame onto the template), where it fits enough and moves no further than given."""
        # the true frame is the predicted one moved by delta's inverse
        correction = np.linalg.inv(delta)
        angle = float(np.degrees(Rotation.from_matrix(correction[:3, :3]).magnitude()))
        distance = float(np.linalg.norm((pose @ correction)[:3, 3] - pose[:3, 3]))
        accepted = fitness >= MIN_FITNESS and angle <= max_angle_deg and distance <= max_distance
        if not accepted:
            return Refinement(pose, fitness, angle, distance, False)
        refined = pose @ correction
        if keep_depth:
            approach = refined[:3, 2]
            refined[:3, 3] += approach * float(approach @ (pose[:3, 3] - refined[:3, 3]))
        return Refinement(refined, fitness, angle, distance, True)

    def refine_turns(
        self,
        xyz: np.ndarray,
        candidates: np.ndarray,
        fallback: np.ndarray,
        keep_depth: bool = True,
    ) -> Refinement:
        """The poses several turns of one scene predicted (``candidates`` (K, 4, 4),
        :mod:`riemann.policy.turns`), verified by registration: each is refined, and the
        accepted ones that agree with the best-fitting one are averaged. Without an
        accepted one, ``fallback`` (the turns' own average) is refined.

        The largest agreeing set of turns can be wrong together: on a tipped mug (NP) six
        of eight turns read the handle on the wrong side (D_geo 1.98, fitting 30 % of the
        points), where the two others, refined, fit 85 % and came within 0.01 of the
        expert's grasp. The demonstrations decide which reading the scene supports.
        """
        refine = partial(self.refine, xyz, keep_depth=keep_depth)
        if len(candidates) == 1:
            return refine(candidates[0])
        accepted = [r for r in map(refine, candidates) if r.accepted]
        if not accepted:
            return refine(fallback)
        best = max(accepted, key=lambda r: r.fitness)  # ties: the earliest turn
        poses = np.array([r.pose for r in accepted])
        near = agreement(poses, best.pose[None])[:, 0]
        return Refinement(mean_pose(poses[near]), best.fitness, best.angle_deg, best.distance, True)

    def state(self) -> dict[str, torch.Tensor]:
        """Tensors a weights-only checkpoint holds (:data:`CHECKPOINT_KEY`)."""
        return {
            "points": torch.as_tensor(self.points, dtype=torch.float32),
            "centre": torch.as_tensor(self.centre, dtype=torch.float64),
            "radius": torch.tensor(self.radius, dtype=torch.float64),
        }

    @classmethod
    def from_state(
        cls, state: dict[str, torch.Tensor], source: str, key: str = CHECKPOINT_KEY
    ) -> RegistrationTemplate:
        """The template of a checkpoint's entry ``key``; errors name ``source`` and it."""
        try:
            points = state["points"].double().numpy()
            centre, radius = state["centre"].double().numpy(), float(state["radius"])
        except (KeyError, TypeError, AttributeError) as e:
            raise ValueError(f"{source}: a malformed {key} ({e!r})") from e
        if points.ndim != 2 or points.shape[1] != 3 or centre.shape != (3,) or radius <= 0:
            raise ValueError(
                f"{source}: {key} needs points (M, 3), centre (3,) and a radius > 0, "
                f"got {tuple(points.shape)}, {tuple(centre.shape)}, {radius}"
            )
        return cls(points, centre, radius)


def held_template(demos: Sequence[Demo], radius: float) -> RegistrationTemplate | None:
    """The object in the hand as the demonstrations held it: each demo's scene without the
    hand's points, in the frame of the hand (``tcp_pose``), within ``radius`` of it. None
    unless every demo starts with an object in the hand (``meta["holds"]``) and records
    its hand (``hand_mask``, ``tcp_pose``); a warning when some say they hold an object
    and not every one records it, since the place then goes uncorrected."""
    recorded = [
        bool(d.meta.get("holds")) and d.hand_mask is not None and d.tcp_pose is not None
        for d in demos
    ]
    if not demos or not all(recorded):
        if any(d.meta.get("holds") for d in demos):
            warnings.warn(
                f"{recorded.count(False)} of {len(demos)} demos do not record the hand "
                "(meta 'holds', hand_mask and tcp_pose), though some hold the object: no "
                "held template, so the stage is not corrected for how the hand holds it",
                stacklevel=2,
            )
        return None
    return RegistrationTemplate.from_demos(
        [d.without_hand() for d in demos], [d.tcp_pose for d in demos], radius
    )


def in_hand(
    pose: np.ndarray, held: RegistrationTemplate, xyz: np.ndarray, tcp: np.ndarray
) -> Refinement:
    """``pose``, predicted for an object held as the demonstrations held it, moved by how
    it sits in the hand now against how it sat in theirs.

    ``held`` is the stage's :func:`held_template`, ``xyz`` the scene without the hand's
    own points and ``tcp`` the hand's pose. Registered at the hand, the template gives the
    frame N where the hand would be if it held the object as the demonstrations did; the
    hand holds it at inv(N) tcp from there, so it must go to pose inv(N) tcp. A placed
    plane had turned 9-51 degrees in the hand after grasps 0.1 degrees from the expert's
    (4 of 50 T places collided), which a place network looking at the shelf cannot see.
    The demonstrations' own hold is the reference, not the grasp's pose: the place demos
    already include their usual slip (a mug's D_geo 0.02 in T), which a correction for the
    whole slip from the grasp counted twice (mug T place D_geo median 0.019 -> 0.030).
    """
    found = held.refine_hold(xyz, tcp)
    moved = pose @ np.linalg.inv(found.pose) @ tcp if found.accepted else pose
    return Refinement(moved, found.fitness, found.angle_deg, found.distance, found.accepted)
