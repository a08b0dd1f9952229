"""Write the mug of pybullet's asset library (``pybullet_data/objects/mug.obj``) as convex
parts, in this project's mug frame and at the training mug's size, for ``--user-mesh``:
a mug shape no one here designed.

    python scripts/pybullet_mug.py data/meshes/pybullet_mug.obj          # pip downloads the wheel
    python scripts/pybullet_mug.py OUT --wheel pybullet-3.2.7-....whl    # or use one on disk

pybullet's mug stands on z = 0 with its handle on +y, 8.2 cm wide and 10 cm tall; the
mug frame (:mod:`riemann.assets.mug`) has the handle on +x, and the training mug is about
11.4 cm wide and 14 cm tall: the file is turned by -90 degrees about z and scaled by 1.4.
Its own collision file (``mug_col.obj``) closes the cup into one solid hull, so the cup
is split by CoACD (``pip install coacd``; about 2 minutes) and the handle, an open tube,
into overlapping arcs, each part one OBJ object.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import trimesh

MEMBER = "pybullet_data/objects/mug.obj"
HANDLE_ARCS = 10
SCALE = 1.4  # 0.041 m -> 0.057 m radius, 0.10 m -> 0.14 m height: the training mug's


def download_wheel(folder: Path) -> Path:
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "download",
            "pybullet==3.2.7",
            "--no-deps",
            "-q",
            "-d",
            str(folder),
        ],
        check=True,
    )
    return next(folder.glob("pybullet-*.whl"))


def cup_parts(cup: trimesh.Trimesh) -> list[trimesh.Trimesh]:
    """The cup (closed, with its cavity) as CoACD's convex parts."""
    import coacd

    coacd.set_log_level("error")
    result = coacd.run_coacd(coacd.Mesh(cup.vertices, cup.faces), threshold=0.05, seed=0)
    return [trimesh.convex.convex_hull(np.asarray(v)) for v, _ in result]


def handle_parts(handle: trimesh.Trimesh) -> list[trimesh.Trimesh]:
    """The handle, a tube bent in the yz plane, as hulls of overlapping arcs about its
    bend's centre (its open ends leave no volume for a decomposition)."""
    v = handle.vertices
    centre = np.array([v[:, 1].min(), (v[:, 2].min() + v[:, 2].max()) / 2])
    angle = np.arctan2(v[:, 2] - centre[1], v[:, 1] - centre[0])
    edges = np.linspace(angle.min(), angle.max(), HANDLE_ARCS + 1)
    overlap = 0.25 * (edges[1] - edges[0])
    return [
        trimesh.convex.convex_hull(v[(angle >= a - overlap) & (angle <= b + overlap)])
        for a, b in zip(edges[:-1], edges[1:], strict=True)
    ]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--wheel", type=Path, help="a pybullet wheel on disk (else pip downloads it)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        wheel = args.wheel or download_wheel(Path(tmp))
        with zipfile.ZipFile(wheel) as z:
            text = z.read(MEMBER).decode()
    mesh = trimesh.load(trimesh.util.wrap_as_stream(text), file_type="obj", force="mesh")
    mesh.merge_vertices()
    cup, handle = sorted(mesh.split(only_watertight=False), key=lambda b: -len(b.faces))
    parts = cup_parts(cup) + handle_parts(handle)
    turn = trimesh.transformations.rotation_matrix(-np.pi / 2, [0, 0, 1])
    turn[:3, :3] *= SCALE
    lines, offset = [], 1
    for i, part in enumerate(parts):
        part.apply_transform(turn)
        lines.append(f"o part{i}")
        lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in part.vertices]
        lines += [f"f {a + offset} {b + offset} {c + offset}" for a, b, c in part.faces]
        offset += len(part.vertices)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    print(f"{args.out}: {len(parts)} convex parts")
    return 0


if __name__ == "__main__":
    sys.exit(main())
