"""The predict server on a free loopback port, driven by a real HTTP client: concurrent
clients get poses, malformed requests a 4xx, and the server stays up."""

from __future__ import annotations

from riemann.bench.server import MALFORMED, drive, free_port, running_server

SHIPPED = {"pick": "results/checkpoints/mug_on_rack/pick.ckpt"}


def test_the_server_answers_concurrent_clients_and_refuses_bad_input():
    port = free_port()
    with running_server(SHIPPED, port):
        result = drive(f"http://127.0.0.1:{port}", "pick", requests_total=12, clients=4)
    assert result["failed"] == 0
    assert len(result["malformed"]) == len(MALFORMED) >= 20
    bad = {name: code for name, code in result["malformed"].items() if not 400 <= code < 500}
    assert not bad, f"answered without a 4xx: {bad}"
    assert result["malformed"]["huge"] == 413 and result["malformed"]["unknown stage"] == 404
    assert result["alive_after"]
