"""``python -m riemann.predict --checkpoint CKPT --cloud FILE [--out pose.json] [--turns K]
[--tcp-pose TCP.json [--hand-mask MASK.npy]]``: one pose.

``FILE`` is a scene in the world frame: ``.npz`` (``xyz``, ``rgb``), ``.ply``, ``.pcd`` or
an RGB-D capture description ``.json`` (:mod:`riemann.data.clouds`). A place that holds
the object is corrected for how the hand holds it (``ScenePolicy.predict``) given the
hand's pose, ``TCP.json`` (a 4x4 list), and, beside a point-cloud file, ``MASK.npy``
((N,) bool, the robot's own points), the files a recording of the hand has
(:mod:`riemann.ingest`). Prints and writes ``{"pose": 4x4, "direction": [3] or null,
"saliency_point": [3], "seconds": s, "in_hand": {...} or null}``, where ``seconds`` is
the policy's time (pre-processing and networks, the file read excluded).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from riemann.data.clouds import read_cloud, read_hand_mask
from riemann.data.demo import mask_error
from riemann.files import write_json
from riemann.geometry import rigid_transform_error

if TYPE_CHECKING:
    from riemann.policy.registration import Refinement


def prediction_json(prediction: dict, seconds: float) -> dict:
    """A :meth:`RiEMannPolicy.predict` result as plain JSON values."""
    direction, held = prediction["direction"], prediction.get("in_hand")
    return {
        "pose": prediction["pose"].tolist(),
        "direction": None if direction is None else direction.tolist(),
        "saliency_point": prediction["saliency_point"].tolist(),
        "seconds": seconds,
        "in_hand": None if held is None else _registration_json(held),
    }


def _registration_json(found: Refinement) -> dict:
    """What the in-hand registration found, as plain JSON values."""
    return {
        "accepted": found.accepted,
        "fitness": found.fitness,
        "angle_deg": found.angle_deg,
        "distance": found.distance,
    }


def add_settings_arguments(parser: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """``--turns K``, ``--modes K`` and ``--no-refine``, overriding what the checkpoint
    records (:mod:`riemann.policy.settings`; None otherwise)."""
    parser.add_argument(
        "--turns",
        type=int,
        help="turns of the scene to average (default: as the checkpoint records)",
    )
    parser.add_argument(
        "--modes",
        type=int,
        help="read the scene from this many modes of phi, for registration to choose "
        "between (default: as the checkpoint records)",
    )
    parser.add_argument(
        "--no-refine",
        dest="refine",
        action="store_false",
        default=None,
        help="keep the network's pose: no registration onto the training demos",
    )


def read_tcp_pose(path: Path) -> np.ndarray:
    """The hand's pose from a JSON file of a 4x4 list."""
    try:
        pose = np.asarray(json.loads(path.read_text()), dtype=np.float64)
    except (OSError, json.JSONDecodeError, TypeError, ValueError) as e:
        raise ValueError(f"{path}: expected a JSON 4x4 list, the hand's pose ({e})") from e
    if (why := rigid_transform_error(pose)) is not None:
        raise ValueError(f"{path}: the hand's pose must be a rigid 4x4 transform: {why}")
    return pose


def _checked_mask(path: Path, cloud: Path, num_points: int) -> np.ndarray:
    mask = read_hand_mask(path, cloud)
    if (why := mask_error(mask, num_points)) is not None:
        raise ValueError(f"{path}: the hand mask of {cloud.name} {why}")
    return mask


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(
        prog="python -m riemann.predict", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("--checkpoint", type=Path, required=True)
    ap.add_argument("--cloud", type=Path, required=True)
    ap.add_argument("--out", type=Path, help="also write the JSON here")
    ap.add_argument("--tcp-pose", type=Path, help="JSON 4x4: the hand's pose, for a place")
    ap.add_argument("--hand-mask", type=Path, help=".npy (N,) bool: the robot's own points")
    add_settings_arguments(ap)
    args = ap.parse_args(argv)
    if args.hand_mask is not None and args.tcp_pose is None:
        ap.error("--hand-mask needs --tcp-pose: the hand's pose places its points")
    from riemann.policy import load_policy

    xyz, rgb = read_cloud(args.cloud)
    tcp = None if args.tcp_pose is None else read_tcp_pose(args.tcp_pose)
    mask = None if args.hand_mask is None else _checked_mask(args.hand_mask, args.cloud, len(xyz))
    policy = load_policy(args.checkpoint)
    t0 = time.perf_counter()
    prediction = policy.predict(
        xyz, rgb, args.turns, args.refine, tcp_pose=tcp, hand_mask=mask, modes=args.modes
    )
    result = prediction_json(prediction, time.perf_counter() - t0)
    print(json.dumps(result, indent=2))
    if args.out is not None:
        write_json(args.out, result)
    return result


if __name__ == "__main__":
    main()
