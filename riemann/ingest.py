"""``python -m riemann.ingest``: a user's recordings (or the authors' demos) as a demo folder.

Recordings: one sub-folder per demonstration, sorted by name, each with the scene (a
``cloud.npz``, ``cloud.ply``, ``cloud.pcd`` or an RGB-D ``capture.json``, see
:mod:`riemann.data.clouds`) and ``target.json``, ``{"pose": 4x4 end-effector pose in the
world frame, "direction": [x, y, z] (articulated tasks only)}``, the gripper's column 2
its approach axis. A stage that starts with the object in the hand (a place) may also
record the hand: ``"holds": "<the stage that grasped it>"`` and ``"tcp_pose": 4x4`` (the
hand's pose when the scene was captured) in ``target.json``, and ``hand_mask.npy``, (N,)
bool, the scene's points that are the robot's own, in the scene file's order (a point
cloud file, not an RGB-D capture, whose fused order is ours). Its policy then learns
how the demonstrations held the object and corrects the place for how the hand holds it
now (:func:`riemann.policy.registration.in_hand`). ::

    python -m riemann.ingest --recordings my_rig/ --task mug_on_rack --stage pick --out data/
    python -m riemann.ingest --authors demo.npz --task mug_on_rack --stage pick --out data/

write ``data/<task>/<stage>/<setting>/episode_XXXXXX.npz`` (one per recording, or per
trajectory and frame of the authors' file), which ``python -m riemann.fit --data.task
<task> --data.stage <stage>`` trains on. Every file is validated; a bad one is named.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from tqdm import tqdm

from riemann.data.authors import read_authors
from riemann.data.clouds import CLOUD_SUFFIXES, read_cloud, read_hand_mask
from riemann.data.demo import Demo, demo_dir, demo_filename, validate_demo, write_demo

SCENE_NAMES = [f"cloud{s}" for s in CLOUD_SUFFIXES if s != ".json"] + ["capture.json"]
HAND_MASK = "hand_mask.npy"


def read_recording(folder: Path, task: str, stage: str) -> Demo:
    """One recording folder as a demo (its scene file and ``target.json``)."""
    scenes = [folder / n for n in SCENE_NAMES if (folder / n).is_file()]
    if len(scenes) != 1:
        raise ValueError(f"{folder}: expected exactly one of {SCENE_NAMES}, found {len(scenes)}")
    target_file = folder / "target.json"
    if not target_file.is_file():
        raise FileNotFoundError(f"{target_file}: no such file (the demonstrated target pose)")
    try:
        target = json.loads(target_file.read_text())
        pose = np.asarray(target["pose"], dtype=np.float64)
        direction, tcp = (
            None if target.get(k) is None else np.asarray(target[k], dtype=np.float64)
            for k in ("direction", "tcp_pose")
        )
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
        raise ValueError(
            f'{target_file}: expected {{"pose": 4x4, "direction": [3] or absent, '
            f'"holds": stage or absent, "tcp_pose": 4x4 or absent}} ({e})'
        ) from e
    xyz, rgb = read_cloud(scenes[0])
    meta = {"task": task, "stage": stage, "source": str(folder)}
    if target.get("holds"):
        meta["holds"] = str(target["holds"])
    demo = Demo(
        xyz, rgb, pose, direction, meta, hand_mask=_hand_mask(folder, scenes[0]), tcp_pose=tcp
    )
    return validate_demo(demo, str(folder))


def _hand_mask(folder: Path, scene: Path) -> np.ndarray | None:
    """The recording's ``hand_mask.npy``, if it has one, beside a point-cloud file."""
    path = folder / HAND_MASK
    return read_hand_mask(path, scene) if path.is_file() else None


def ingest(demos: list[Demo], out: Path, task: str, stage: str, setting: str) -> list[Path]:
    """Write ``demos`` as episodes 0, 1, ... of ``out/<task>/<stage>/<setting>/``."""
    folder = demo_dir(out, task, stage, setting)
    paths = []
    for i, demo in enumerate(tqdm(demos, desc=f"write {folder}", unit="demo")):
        demo.meta.update(seed=i, setting=setting)
        paths.append(write_demo(folder / demo_filename(i), demo))
    return paths


def main(argv: list[str] | None = None) -> list[Path]:
    ap = argparse.ArgumentParser(
        prog="python -m riemann.ingest", description=__doc__.split("\n\n")[0]
    )
    source = ap.add_mutually_exclusive_group(required=True)
    source.add_argument("--recordings", type=Path, help="a folder of recording folders")
    source.add_argument("--authors", type=Path, help="an authors' demo.npz (HeegerGao/RiEMann)")
    ap.add_argument("--task", required=True)
    ap.add_argument("--stage", required=True)
    ap.add_argument("--setting", default="T")
    ap.add_argument("--out", type=Path, default=Path("data"))
    args = ap.parse_args(argv)
    if args.authors is not None:
        demos = read_authors(args.authors, args.task, args.stage)
    else:
        if not args.recordings.is_dir():
            raise SystemExit(f"{args.recordings}: not a folder of recordings")
        folders = sorted(p for p in args.recordings.iterdir() if p.is_dir())
        if not folders:
            raise SystemExit(f"{args.recordings}: no recording folders inside")
        demos = [read_recording(f, args.task, args.stage) for f in tqdm(folders, desc="read")]
    paths = ingest(demos, args.out, args.task, args.stage, args.setting)
    print(f"wrote {len(paths)} demos to {paths[0].parent}")
    return paths


if __name__ == "__main__":
    main()
