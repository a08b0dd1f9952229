"""A checkpoint's registration templates, made from its training demos and written into it.

``riemann register CKPT`` (``python -m riemann.policy.templates``) reads the demonstrations a
checkpoint records it was trained on (:class:`riemann.training.callbacks.RecordDemos`),
builds the policy's templates from them (:meth:`ScenePolicy.build_templates`,
:mod:`riemann.policy.registration`) and writes them into the file, so that a checkpoint
can get or remake its templates without training. It is a module of its own because it
needs the whole policy package (:func:`riemann.policy.policy_from_checkpoint`), which
imports the registration: kept there, the two would import each other.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

from riemann.data.demo import demo_dir, read_demo
from riemann.files import atomic_write
from riemann.policy import ScenePolicy, policy_from_checkpoint


def write_checkpoint_entries(checkpoint: str | Path, entries: dict[str, dict]) -> None:
    """Write ``entries`` into the checkpoint file ``checkpoint`` (atomically): a policy's
    templates (``ScenePolicy.template_state``), its prediction settings."""
    ckpt = torch.load(checkpoint, map_location="cpu", weights_only=True)
    ckpt.update(entries)
    with atomic_write(checkpoint, binary=True) as f:
        torch.save(ckpt, f)


def templates_of_checkpoint(checkpoint: str | Path, root: str | Path = "data") -> ScenePolicy:
    """The checkpoint's policy with the templates of its training demos (its ``demos``
    record: task, stage, setting, file names, under ``root``), in the region it covers."""
    ckpt = torch.load(checkpoint, map_location="cpu", weights_only=True)
    record = ckpt.get("demos") if isinstance(ckpt, dict) else None
    if not record or not record.get("files"):
        raise ValueError(f"{checkpoint}: no 'demos' record of the files it was trained on")
    folder = demo_dir(Path(root), record["task"], record["stage"], record["setting"])
    missing = [name for name in record["files"] if not (folder / name).exists()]
    if missing:
        seeds = record.get("seeds") or [0]
        raise FileNotFoundError(
            f"{checkpoint}: its training demo {folder / missing[0]} is missing; make them "
            f"with python -m riemann.demos --task {record['task']} --setting "
            f"{record['setting']} --episodes {max(seeds) - min(seeds) + 1} --seed "
            f"{min(seeds)} --out {root}"
        )
    demos = [read_demo(folder / name) for name in record["files"]]
    policy = policy_from_checkpoint(ckpt, str(checkpoint))  # the file is read once
    policy.build_templates(demos)
    return policy


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m riemann.policy.templates",
        description="Write the registration template of a checkpoint's training demos into it.",
    )
    ap.add_argument("checkpoints", nargs="+", type=Path)
    ap.add_argument("--data", type=Path, default=Path("data"), help="the demos' root folder")
    args = ap.parse_args(argv)
    for path in args.checkpoints:
        try:
            policy = templates_of_checkpoint(path, args.data)
        except (ValueError, FileNotFoundError) as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        write_checkpoint_entries(path, policy.template_state())
        held = policy.held_template
        print(
            f"{path}: template of {len(policy.template.points)} points, radius "
            f"{policy.template.radius} m; "
            + ("no held object" if held is None else f"held object of {len(held.points)} points")
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
