"""SAPIEN scene creation and turning convex parts into actors and articulations.

Collision shapes come from the convex parts one by one (an OBJ with one ``o`` object per
part, loaded with ``decomposition="none"``); SAPIEN silently skips a shape it fails to
cook, so every build checks that it got as many shapes as there are parts.
"""

from __future__ import annotations

import hashlib
import os
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import sapien
import trimesh

from riemann.assets import write_parts_obj

TIMESTEP = 1 / 240
FRICTION = (0.8, 0.6)  # static, dynamic

VULKAN_HELP = (
    "SAPIEN found no Vulkan rendering device. On a machine without a GPU it renders "
    "through Mesa's lavapipe driver, which must be Mesa >= 23: on Debian 12 add the "
    "bookworm-backports apt source and run `apt-get install -t bookworm-backports "
    "mesa-vulkan-drivers libvulkan1` (scripts/system-packages.sh does this); on other "
    "systems install your GPU's Vulkan driver or Mesa's mesa-vulkan-drivers. Check with "
    "`vulkaninfo --summary`."
)


class RenderDeviceError(RuntimeError):
    """No Vulkan device for SAPIEN's renderer; the message says how to install one."""


# One render system held for the life of the process: when the last one is freed SAPIEN
# drops its Vulkan context, and the next scene pays the ~10 s shader build again.
_RENDER_KEEPALIVE: list = []


def create_scene(timestep: float = TIMESTEP) -> sapien.Scene:
    """A physics + render scene; a :class:`RenderDeviceError` when Vulkan is missing."""
    try:
        if not _RENDER_KEEPALIVE:
            _RENDER_KEEPALIVE.append(sapien.render.RenderSystem())
        scene = sapien.Scene()
    except RuntimeError as e:
        if "device" in str(e).lower() or "vulkan" in str(e).lower():
            raise RenderDeviceError(f"{VULKAN_HELP} (SAPIEN said: {e})") from e
        raise
    scene.set_timestep(timestep)
    scene.set_ambient_light([0.45, 0.45, 0.45])
    scene.add_directional_light([0.3, 0.6, -1.0], [0.65, 0.65, 0.65])
    scene.add_directional_light([-0.5, -0.4, -0.6], [0.25, 0.25, 0.25])
    return scene


def robot_asset_dir() -> Path:
    """Folder of the Panda URDFs that ``scripts/setup-sim.sh`` extracts."""
    override = os.environ.get("RIEMANN_PANDA_ASSETS")
    path = Path(override) if override else Path(sys.prefix) / "share" / "riemann" / "panda"
    if not (path / "panda_v2_gripper.urdf").is_file():
        raise FileNotFoundError(
            f"{path}: Panda robot assets missing (panda_v2.urdf, panda_v2_gripper.urdf); run "
            "`bash scripts/setup-sim.sh` or set RIEMANN_PANDA_ASSETS to a folder holding them"
        )
    return path


def _cache_dir() -> Path:
    path = Path(tempfile.gettempdir()) / f"riemann-sim-{os.getuid()}"
    path.mkdir(exist_ok=True)
    return path


def _parts_file(parts: Sequence[trimesh.Trimesh]) -> str:
    """An OBJ of ``parts`` in the cache, named by content (written once)."""
    h = hashlib.sha1()
    for p in parts:
        h.update(np.ascontiguousarray(p.vertices, dtype=np.float32).tobytes())
        h.update(np.ascontiguousarray(p.faces, dtype=np.int32).tobytes())
    path = _cache_dir() / f"{h.hexdigest()[:20]}.obj"
    if not path.exists():
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        write_parts_obj(parts, str(tmp))
        os.replace(tmp, path)
    return str(path)


def _add_parts(
    builder: sapien.ActorBuilder,
    parts: Sequence[trimesh.Trimesh],
    material: sapien.physx.PhysxMaterial,
    density: float,
) -> None:
    """Add one convex collision per part and one visual per colour group."""
    builder.add_multiple_convex_collisions_from_file(
        _parts_file(parts), material=material, density=density, decomposition="none"
    )
    groups: dict[tuple[int, ...], list[trimesh.Trimesh]] = {}
    for p in parts:
        groups.setdefault(tuple(int(c) for c in p.visual.face_colors[0, :3]), []).append(p)
    for color, members in groups.items():
        rgb = [c / 255 for c in color]
        mat = sapien.render.RenderMaterial(base_color=[*rgb, 1.0], roughness=0.7)
        builder.add_visual_from_file(_parts_file(members), material=mat)


def _check_shapes(component, n_parts: int, name: str) -> None:
    got = len(component.get_collision_shapes())
    if got != n_parts:
        raise RuntimeError(f"{name}: SAPIEN built {got} collision shapes for {n_parts} parts")


def material(scene: sapien.Scene) -> sapien.physx.PhysxMaterial:
    """The physics material used for every object (friction 0.8 / 0.6, no bounce)."""
    return sapien.physx.PhysxMaterial(FRICTION[0], FRICTION[1], 0.0)


def build_actor(
    scene: sapien.Scene,
    parts: Sequence[trimesh.Trimesh],
    name: str,
    pose: np.ndarray,
    body_type: str = "dynamic",
    density: float = 500.0,
) -> sapien.Entity:
    """An actor made of ``parts`` at the 4x4 world ``pose`` (dynamic, static or kinematic)."""
    builder = scene.create_actor_builder()
    _add_parts(builder, parts, material(scene), density)
    builder.set_physx_body_type(body_type)
    builder.set_initial_pose(to_sapien(pose))
    entity = builder.build(name=name)
    _check_shapes(physx_body(entity), len(parts), name)
    return entity


def build_revolute(
    scene: sapien.Scene,
    base: Sequence[trimesh.Trimesh],
    moving: Sequence[trimesh.Trimesh],
    joint_origin: np.ndarray,
    limit: float,
    name: str,
    pose: np.ndarray,
    damping: float = 0.6,
    friction: float = 0.02,
) -> sapien.physx.PhysxArticulation:
    """A fixed-base articulation: ``moving`` turns about the vertical axis at ``joint_origin``.

    ``moving`` is given in its own frame, whose origin is on the joint axis; the joint
    range is ``[0, limit]`` radians, positive counter-clockwise about +z.
    """
    ab = scene.create_articulation_builder()
    root = ab.create_link_builder()
    root.set_name(f"{name}_base")
    _add_parts(root, base, material(scene), 500.0)
    link = ab.create_link_builder(root)
    link.set_name(f"{name}_handle")
    _add_parts(link, moving, material(scene), 500.0)
    x_to_z = sapien.Pose(q=[np.sqrt(0.5), 0.0, -np.sqrt(0.5), 0.0])  # joint axis x -> z
    link.set_joint_name(f"{name}_joint")
    link.set_joint_properties(
        "revolute",
        limits=[[0.0, limit]],
        pose_in_parent=sapien.Pose(p=joint_origin, q=x_to_z.q),
        pose_in_child=x_to_z,
        friction=friction,
        damping=damping,
    )
    ab.set_initial_pose(to_sapien(pose))
    art = ab.build(fix_root_link=True)
    art.set_name(name)
    base_link, handle_link = art.get_links()
    _check_shapes(base_link, len(base), f"{name} base")
    _check_shapes(handle_link, len(moving), f"{name} handle")
    return art


def physx_body(entity: sapien.Entity):
    """The rigid-body component of an actor entity."""
    for comp in entity.get_components():
        if isinstance(comp, sapien.physx.PhysxRigidBaseComponent):
            return comp
    raise ValueError(f"{entity.name}: no physics body")


def to_sapien(T: np.ndarray) -> sapien.Pose:
    """A 4x4 matrix as a ``sapien.Pose``."""
    return sapien.Pose(np.asarray(T, dtype=np.float64))


def to_matrix(pose: sapien.Pose) -> np.ndarray:
    """A ``sapien.Pose`` as a float64 4x4 matrix."""
    return np.asarray(pose.to_transformation_matrix(), dtype=np.float64)
