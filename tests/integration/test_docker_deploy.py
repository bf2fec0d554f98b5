"""Docker for real: the image built here (``make docker-image``: a Debian base made by
debootstrap, the project from a wheelhouse made on the host; nothing pulled), the compose
files run as they are, one container per node on a private network, talking only through
the project's own Zenoh router; the trace equals the in-process one. Everything a test makes
(containers, networks) is removed, also when it fails. Skips where no Docker engine answers.
The image and the deployments are the fixtures of ``conftest.py``; the faults across hosts
are ``test_docker_faults.py``.
"""

from __future__ import annotations

import json
import re
import subprocess
import time
import urllib.request
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from hil.config import CONFIG_DIR
from hil.runtime import load_scenario, run_scenario
from hil.runtime.timing import SUPERVISOR_MARGIN_S

RUN_TIMEOUT_S = 600.0
"""Far above a healthy run (image start, imports, the run): a hang fails, never stalls."""
Deployment = Any  # tests/integration/conftest.py's (the ``deploy`` fixture makes them)
# compose file, its scenario, simulated seconds, node services (each its own container)
CASES = {
    "single_joint": (
        "compose.yaml",
        CONFIG_DIR / "single_joint.yaml",
        0.5,
        ("plant", "boards", "pc"),
    ),
    "whole_body": (
        "compose.whole_body.yaml",
        CONFIG_DIR / "scenarios" / "stance.yaml",
        3.0,
        ("plant", "boards_left_arm", "boards_left_leg", "boards_right_arm", "boards_right_leg",
         "boards_waist", "pc"),
    ),
}  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("which", sorted(CASES))
def test_compose_up_matches_inprocess(
    which: str, deploy: Callable[..., Deployment], tmp_path: Path
) -> None:
    compose_file, config, duration, node_services = CASES[which]
    deployment = deploy(compose_file, tmp_path, duration)
    t0 = time.perf_counter()
    deployment.run("up", "-d", "--no-build")
    metrics_file = tmp_path / "metrics.json"
    net = f"{deployment.project}_hil"
    addresses: dict[str, str] = {}  # a container's address while it runs (gone once it exits)
    deadline = time.monotonic() + RUN_TIMEOUT_S
    while not metrics_file.exists():
        containers = deployment.containers()
        for s, c in containers.items():
            ip = c["NetworkSettings"]["Networks"].get(net, {}).get("IPAddress")
            if ip:
                addresses[s] = ip
        failed = {
            s: c["State"]["ExitCode"]
            for s, c in containers.items()
            if c["State"]["Status"] == "exited" and c["State"]["ExitCode"] != 0
        }
        assert not failed, f"containers failed: {failed}\n{deployment.logs()}"
        assert time.monotonic() < deadline, (
            f"no metrics.json in {RUN_TIMEOUT_S} s\n{deployment.logs()}"
        )
        time.sleep(1.0)
    print(f"docker compose up of {which}, {duration} s simulated: {time.perf_counter() - t0:.1f} s")
    time.sleep(0.5)  # metrics.json is written in one go; let the write finish
    metrics = json.loads(metrics_file.read_text())
    ref = run_scenario(load_scenario(config, duration_s=duration))
    assert metrics["trace_sha256"] == ref.trace.sha256

    # several hosts: each node its own container and address on the internal network
    containers = deployment.containers()
    inspect = json.loads(
        subprocess.run(["docker", "network", "inspect", net], capture_output=True, text=True,
                       check=True).stdout
    )[0]  # fmt: skip
    assert inspect["Internal"] is True
    hosts = (*node_services, "router", "supervisor")
    assert set(hosts) <= set(addresses), addresses
    assert len({addresses[s] for s in hosts}) == len(hosts), addresses
    for s in (*node_services, "router"):
        assert set(containers[s]["NetworkSettings"]["Networks"]) == {net}, s

    # the web viewer is published and still served after the run
    assert containers["supervisor"]["State"]["Status"] == "running"
    with urllib.request.urlopen(f"http://127.0.0.1:{deployment.web_port}/", timeout=30) as r:
        assert r.status == 200


@pytest.mark.slow
def test_a_killed_board_host_is_named_by_its_peers(
    deploy: Callable[..., Deployment], tmp_path: Path
) -> None:
    """``docker kill`` of the board host's container mid-run: the lockstep stops, the plant
    and the PC fail naming the silent peer within the peer timeout (4 s here), the
    supervisor exits non-zero naming it too; nothing hangs."""
    timeout_s = 4.0
    deployment = deploy("compose.yaml", tmp_path, 600.0, {"HIL_PEER_TIMEOUT_S": f"{timeout_s:g}"})
    deployment.run("up", "-d", "--no-build")
    deployment.wait_ticking(("plant", "boards", "pc", "supervisor"))
    deployment.docker("kill", deployment.containers()["boards"]["Id"])
    codes = deployment.wait_exited(
        ("plant", "pc", "supervisor"), 2 * timeout_s + SUPERVISOR_MARGIN_S + 60.0
    )
    assert all(c != 0 for c in codes.values()), deployment.logs()
    for s in ("plant", "pc", "supervisor"):
        log = deployment.log(s)
        assert re.search(r"boards[/.]rig", log), log[-3000:]  # its node or CAN name
    assert "silent: boards/rig" in deployment.log("supervisor")
