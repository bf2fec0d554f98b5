"""The compose files' services against the CLI, and their commands run as local processes
(a local `hil router` in the router service's place), where no Docker engine is needed;
tests/integration/test_docker_deploy.py runs the same files in Docker."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from bus.zenoh.session import free_tcp_port
from hil.config import CONFIG_DIR
from hil.runtime import load_scenario, run_scenario
from hil.runtime.topology import topology

ROOT = Path(__file__).resolve().parents[2]
# compose file, its scenario, the simulated seconds of the local run
FILES = {
    "single_joint": (ROOT / "docker" / "compose.yaml", CONFIG_DIR / "single_joint.yaml", 0.4),
    "whole_body": (
        ROOT / "docker" / "compose.whole_body.yaml",
        CONFIG_DIR / "scenarios" / "stance.yaml",
        0.15,
    ),
}


@pytest.mark.parametrize("which", sorted(FILES))
def test_compose_file_has_one_service_per_node_through_the_router(which: str) -> None:
    compose, config, _ = FILES[which]
    spec = yaml.safe_load(compose.read_text())
    services = spec["services"]
    assert services["router"]["command"][0] == "router"  # the project's own router
    assert {s["image"] for s in services.values()} == {"humanoid-hil:latest"}
    nodes = [s for s in services.values() if s["command"][0] == "node"]
    roles = {s["command"][1] for s in nodes}
    scenario = load_scenario(config)
    assert roles == set(topology(scenario).process_roles(scenario.deploy.boards))
    for s in nodes:  # only through the router, on the internal network
        assert s["command"][-3:] == ["--connect", "tcp/router:7447", "--client"]
        assert s["networks"] == ["hil"]
    assert spec["networks"]["hil"]["internal"] is True
    for s in services.values():
        cmd = s.get("command", [])
        if "--config" in cmd:
            assert (ROOT / cmd[cmd.index("--config") + 1]).exists()
    assert (ROOT / "docker" / "Dockerfile").exists()


@pytest.mark.parametrize("which", sorted(FILES))
def test_compose_commands_run_the_lockstep_bit_identically(which: str, tmp_path: Path) -> None:
    compose, config, duration = FILES[which]
    spec = yaml.safe_load(compose.read_text())
    hub = f"tcp/127.0.0.1:{free_tcp_port()}"
    router = [sys.executable, "-m", "hil.cli", "router", "--listen", hub]
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    extra = ["--duration", str(duration)]

    def localise(cmd: list[str]) -> list[str]:
        cmd = [hub if c == "tcp/router:7447" else c for c in cmd]
        if "--out" in cmd:
            cmd[cmd.index("--out") + 1] = str(tmp_path)
        if "--rerun" in cmd:
            cmd[cmd.index("--rerun") + 1] = "none"
        return [sys.executable, "-m", "hil.cli", *cmd, *extra]

    sup_cmd = localise(spec["services"]["supervisor"]["command"])
    logs: list[Path] = []

    def start(cmd: list[str]) -> subprocess.Popen[bytes]:
        log = tmp_path / f"proc{len(logs)}.log"
        logs.append(log)
        with log.open("wb") as f:
            return subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=f, stderr=subprocess.STDOUT)

    def tails() -> str:
        return "\n".join(f"--- {log.name}:\n{log.read_text()[-2000:]}" for log in logs)

    procs = [start(router), start(sup_cmd)]
    try:
        for s in spec["services"].values():
            if s.get("command", [None])[0] == "node":
                procs.append(start(localise(s["command"])))
        assert procs[1].wait(timeout=120) == 0, tails()
        for p in procs[2:]:
            assert p.wait(timeout=30) == 0, tails()
        assert procs[0].poll() is None, tails()  # the router serves until stopped
        procs[0].terminate()
        assert procs[0].wait(timeout=10) == 0, tails()  # SIGTERM: a clean stop
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
                p.wait(timeout=10)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    ref = run_scenario(load_scenario(config, duration_s=duration))
    assert metrics["runtime"] == "multiprocess"
    assert metrics["trace_sha256"] == ref.trace.sha256
