"""``python -m riemann.predict --checkpoint CKPT --cloud FILE [--out pose.json] [--turns K]``:
one pose.

``FILE`` is a scene in the world frame: ``.npz`` (``xyz``, ``rgb``), ``.ply``, ``.pcd`` or
an RGB-D capture description ``.json`` (:mod:`riemann.data.clouds`). Prints and writes
``{"pose": 4x4, "direction": [3] or null, "saliency_point": [3], "seconds": s}``, where
``seconds`` is the policy's time (pre-processing and networks, the file read excluded).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import TYPE_CHECKING

from riemann.data.clouds import read_cloud
from riemann.files import write_json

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


def add_refine_argument(parser: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """``--no-refine``: keep the networks' poses (``args.refine`` False); by default a
    checkpoint's registration template refines them (:mod:`riemann.policy.registration`)."""
    parser.add_argument(
        "--no-refine",
        dest="refine",
        action="store_false",
        help="keep the network's pose: no registration onto the training demos",
    )


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(
        prog="python -m riemann.predict", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("--checkpoint", type=Path, required=True)
    ap.add_argument("--cloud", type=Path, required=True)
    ap.add_argument("--out", type=Path, help="also write the JSON here")
    ap.add_argument("--turns", type=int, default=1, help="turns of the scene to average")
    add_refine_argument(ap)
    args = ap.parse_args(argv)
    from riemann.policy import load_policy

    xyz, rgb = read_cloud(args.cloud)
    policy = load_policy(args.checkpoint)
    t0 = time.perf_counter()
    result = prediction_json(
        policy.predict(xyz, rgb, args.turns, args.refine), time.perf_counter() - t0
    )
    print(json.dumps(result, indent=2))
    if args.out is not None:
        write_json(args.out, result)
    return result


if __name__ == "__main__":
    main()
