"""The predict server on a free loopback port, driven by a real HTTP client: concurrent
clients get poses, malformed requests a 4xx, and the server stays up."""

from __future__ import annotations

import numpy as np

from riemann.bench.server import MALFORMED, drive, free_port, running_server
from riemann.geometry import geodesic_distance

from .helpers import slipped_hold_scene

SHIPPED = {"pick": "results/checkpoints/mug_on_rack/pick.ckpt"}
PLACE = "results/checkpoints/mug_on_rack/place.ckpt"


def test_the_server_answers_concurrent_clients_and_refuses_bad_input():
    port = free_port()
    with running_server(SHIPPED, port):
        result = drive(f"http://127.0.0.1:{port}", "pick", requests_total=12, clients=4)
    assert result["failed"] == 0
    assert len(result["malformed"]) == len(MALFORMED) >= 20
    bad = {name: code for name, code in result["malformed"].items() if not 400 <= code < 500}
    assert not bad, f"answered without a 4xx: {bad}"
    assert result["malformed"]["huge"] == 413 and result["malformed"]["unknown stage"] == 404
    assert result["malformed"]["a misspelt field (tcp_pos)"] == 422
    assert result["alive_after"]


def test_a_served_place_is_corrected_for_the_hand_it_is_given():
    """A request with the hand's pose and points gets the place ``predict`` gives for
    them, with what the in-hand registration found; a pick has nothing to correct."""
    from fastapi.testclient import TestClient

    from riemann.policy import load_policy
    from riemann.serve import create_app

    policy = load_policy(PLACE)
    scene = slipped_hold_scene(policy.held_template.points)
    xyz, rgb, tcp, mask = (scene[k] for k in ("xyz", "rgb", "tcp_pose", "hand_mask"))
    body = {"xyz": xyz.tolist(), "rgb": rgb.tolist(), "tcp_pose": tcp.tolist()}
    body["hand_mask"] = mask.tolist()
    client = TestClient(create_app({**SHIPPED, "place": PLACE}))
    place = client.post("/predict/place", json=body).json()
    expected = policy.predict(xyz, rgb, tcp_pose=tcp, hand_mask=mask)
    assert expected["in_hand"].accepted
    plain = policy.predict(xyz, rgb)["pose"]
    assert geodesic_distance(expected["pose"], plain) > 0.05
    np.testing.assert_allclose(place["pose"], expected["pose"], atol=1e-6)
    assert place["in_hand"]["accepted"] == expected["in_hand"].accepted
    assert place["in_hand"]["fitness"] == expected["in_hand"].fitness
    assert client.post("/predict/pick", json=body).json()["in_hand"] is None
    misspelt = client.post("/predict/place", json={**body, "tcp_pos": body.pop("tcp_pose")})
    assert misspelt.status_code == 422 and "tcp_pos" in misspelt.text
