"""The docker compose topology, run here without Docker: the same commands as the compose
services, as local processes, with the supervisor standing in for the Zenoh router's hub."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import yaml

from bus.zenoh_session import free_tcp_port
from hil.config import CONFIG_DIR, load_scenario
from hil.runtime import run_scenario
from hil.runtime.multiprocess import node_names

ROOT = Path(__file__).resolve().parents[2]
COMPOSE = ROOT / "docker" / "compose.yaml"


def test_compose_file_has_one_service_per_node_and_no_scouting() -> None:
    spec = yaml.safe_load(COMPOSE.read_text())
    services = spec["services"]
    assert "--no-multicast-scouting" in services["zenohd"]["command"]
    roles = {s["command"][1] for s in services.values() if s.get("command", [None])[0] == "node"}
    scenario = load_scenario(CONFIG_DIR / "single_joint.yaml")
    assert roles == set(node_names(scenario))
    for s in services.values():
        cmd = s.get("command", [])
        if "--config" in cmd:
            assert (ROOT / cmd[cmd.index("--config") + 1]).exists()
    assert (ROOT / "docker" / "Dockerfile").exists()


def test_compose_commands_run_the_lockstep_bit_identically(tmp_path: Path) -> None:
    spec = yaml.safe_load(COMPOSE.read_text())
    hub = f"tcp/127.0.0.1:{free_tcp_port()}"
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    extra = ["--duration", "0.4"]

    def localise(cmd: list[str]) -> list[str]:
        cmd = [hub if c == "tcp/zenohd:7447" else c for c in cmd]
        if "--out" in cmd:
            cmd[cmd.index("--out") + 1] = str(tmp_path)
        if "--rerun" in cmd:
            cmd[cmd.index("--rerun") + 1] = "none"
        return [sys.executable, "-m", "hil.cli", *cmd, *extra]

    sup_cmd = localise(spec["services"]["supervisor"]["command"])
    sup_cmd[sup_cmd.index("--connect")] = "--listen"
    procs = [subprocess.Popen(sup_cmd, cwd=ROOT, env=env)]
    try:
        for s in spec["services"].values():
            if s.get("command", [None])[0] == "node":
                procs.append(subprocess.Popen(localise(s["command"]), cwd=ROOT, env=env))
        assert procs[0].wait(timeout=120) == 0
        for p in procs[1:]:
            assert p.wait(timeout=30) == 0
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    ref = run_scenario(load_scenario(CONFIG_DIR / "single_joint.yaml", duration_s=0.4))
    assert metrics["runtime"] == "multiprocess"
    assert metrics["trace_sha256"] == ref.trace.sha256
