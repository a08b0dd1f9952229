"""``python -m riemann.serve --checkpoints pick=A.ckpt place=B.ckpt [--port 8000]``: poses
over HTTP for a robot process.

FastAPI on uvicorn: the request is a typed JSON contract whose validation errors name the
field, the robot side needs nothing but an HTTP client (no generated stubs, as gRPC would
need), and ``/docs`` describes the API. Endpoints:

- ``GET /health``: ``{"status": "ok", "stages": [...], "queue_limit": n}``;
- ``POST /predict/{stage}`` with ``{"xyz": [[x, y, z], ...], "rgb": [[r, g, b], ...]}``
  (world frame, metres; ``rgb`` in [0, 1] or 0-255, optional: grey) returns ``{"pose":
  4x4, "direction": [3] or null, "saliency_point": [3], "seconds": s, "in_hand": ...}``.
  A place also takes ``"tcp_pose"`` (4x4, the hand's pose) and ``"hand_mask"`` ((N,)
  bool, the robot's own points): a stage whose checkpoint has a held template is then
  moved by how the hand holds the object (:func:`riemann.policy.registration.in_hand`),
  and ``"in_hand"`` says what that registration found (else null).

Bad input gets a 4xx and a message that names the field, never a crash: 404 for a stage
without a checkpoint, 422 for a body that is not such a cloud (wrong shape, NaN, empty, too
few points), 413 for more than ``MAX_POINTS`` points. Each stage's model answers one request
at a time; at most ``queue_limit`` more wait for it (8 by default), and a request beyond
that gets 503 at once, so a stalled client cannot pile up work.
"""

import argparse
import threading
import time
from pathlib import Path

import numpy as np
from fastapi import FastAPI, HTTPException
from pydantic import BaseModel, ConfigDict, Field

MAX_POINTS = 500_000


class Cloud(BaseModel):
    """The request body: one scene cloud. An unknown field is refused (422, naming it):
    a misspelt ``tcp_pose`` would otherwise give an uncorrected place."""

    model_config = ConfigDict(extra="forbid")

    xyz: list[list[float]] = Field(description="(N, 3) points, world frame, metres")
    rgb: list[list[float]] | None = Field(None, description="(N, 3) colours, [0, 1] or 0-255")
    tcp_pose: list[list[float]] | None = Field(
        None, description="4x4 pose of the hand: a place is corrected for how it holds the object"
    )
    hand_mask: list[bool] | None = Field(None, description="(N,) the robot's own points")


def create_app(
    checkpoints: dict[str, str | Path],
    queue_limit: int = 8,
    turns: int | None = None,
    refine: bool | None = None,
    modes: int | None = None,
) -> FastAPI:
    """The FastAPI application serving one policy per stage, each prediction made as its
    checkpoint records (:mod:`riemann.policy.settings`), ``turns``, ``refine`` and
    ``modes`` given overriding it (:meth:`ScenePolicy.predict`)."""
    from riemann.data.clouds import checked_cloud
    from riemann.policy import load_policy
    from riemann.predict import prediction_json

    if not checkpoints:
        raise ValueError("serve: give at least one STAGE=CKPT")
    policies = {stage: load_policy(path) for stage, path in checkpoints.items()}
    for policy in policies.values():  # a bad count fails at start, not on the first request
        policy.settings.override(turns=turns, refine=refine, modes=modes)
    locks = {stage: threading.Lock() for stage in policies}
    slots = {stage: threading.BoundedSemaphore(queue_limit + 1) for stage in policies}

    app = FastAPI(title="RiEMann policy server")

    @app.get("/health")
    def health() -> dict:
        return {"status": "ok", "stages": sorted(policies), "queue_limit": queue_limit}

    @app.post("/predict/{stage}")
    def predict(stage: str, cloud: Cloud) -> dict:
        if stage not in policies:
            raise HTTPException(
                404, f"stage {stage!r} has no checkpoint; served: {sorted(policies)}"
            )
        if len(cloud.xyz) > MAX_POINTS:
            raise HTTPException(413, f"xyz: {len(cloud.xyz)} points, at most {MAX_POINTS}")
        try:
            xyz, rgb = checked_cloud(cloud.xyz, cloud.rgb, "request")
        except ValueError as e:  # ragged rows, wrong shape, NaN, colours out of range
            raise HTTPException(422, str(e)) from e
        if not slots[stage].acquire(blocking=False):
            raise HTTPException(503, f"stage {stage!r}: {queue_limit} requests already wait")
        try:
            with locks[stage]:
                t0 = time.perf_counter()
                try:
                    tcp, mask = _hand(cloud.tcp_pose, cloud.hand_mask)
                    out = policies[stage].predict(xyz, rgb, turns, refine, tcp, mask, modes=modes)
                except ValueError as e:  # the policy's own checks: range, too few points
                    raise HTTPException(422, str(e)) from e
                return prediction_json(out, time.perf_counter() - t0)
        finally:
            slots[stage].release()

    return app


def _hand(tcp_pose: list | None, hand_mask: list | None) -> tuple:
    """The request's hand fields as arrays (None where absent); a ragged ``tcp_pose``
    raises ValueError, which the caller answers with 422."""
    return (
        None if tcp_pose is None else np.asarray(tcp_pose, dtype=np.float64),
        None if hand_mask is None else np.asarray(hand_mask, dtype=bool),
    )


def main(argv: list[str] | None = None) -> None:
    import uvicorn

    from riemann.evaluation.networks import parse_checkpoints
    from riemann.predict import add_settings_arguments

    ap = argparse.ArgumentParser(
        prog="python -m riemann.serve", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("--checkpoints", nargs="+", required=True, metavar="STAGE=CKPT")
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=8000)
    ap.add_argument("--queue-limit", type=int, default=8, help="requests waiting per model")
    add_settings_arguments(ap)
    args = ap.parse_args(argv)
    app = create_app(
        parse_checkpoints(args.checkpoints), args.queue_limit, args.turns, args.refine, args.modes
    )
    uvicorn.run(app, host=args.host, port=args.port, log_level="warning")


if __name__ == "__main__":
    main()
