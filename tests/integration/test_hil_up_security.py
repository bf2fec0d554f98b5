"""Deployment security, end to end with real processes: every process of ``hil up`` (mesh and
router), ``hil node`` and ``hil router`` listens on loopback only unless the config names
other endpoints; ``hil up`` with access control and mutual TLS through the router runs the
single joint bit-identical to in-process (the grants let the project's own nodes through)."""

from __future__ import annotations

import ipaddress
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import typer.main
import yaml
from test_hil_up import ENV, ROOT, SINGLE_JOINT, UP_TIMEOUT_S, hil_up, lines_of

from bus.zenoh.session import loopback_endpoint
from hil.certs import make_certs
from hil.runtime import load_scenario, run_scenario

_TCP_LISTEN = "0A"


def listening(pid: int) -> list[tuple[str, str, int]]:
    """``(protocol, address, port)`` of every TCP socket ``pid`` listens on and every UDP
    socket it has bound, from /proc (the kernel's view, not the program's)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            link = os.readlink(fd)
        except OSError:
            continue
        if link.startswith("socket:["):
            inodes.add(link[8:-1])
    out = []
    for proto in ("tcp", "tcp6", "udp", "udp6"):
        rows = Path(f"/proc/{pid}/net/{proto}").read_text().splitlines()[1:]
        for row in rows:
            f = row.split()
            local, state, inode = f[1], f[3], f[9]
            if inode not in inodes or (proto.startswith("tcp") and state != _TCP_LISTEN):
                continue
            addr_hex, port_hex = local.split(":")
            raw = bytes.fromhex(addr_hex)
            # /proc prints each 32-bit word in host (little-endian) order
            raw = b"".join(raw[i : i + 4][::-1] for i in range(0, len(raw), 4))
            out.append((proto, str(ipaddress.ip_address(raw)), int(port_hex, 16)))
    return out


def assert_loopback_only(name: str, pid: int, listens: bool = True) -> list[tuple[str, str, int]]:
    """``listens``: the process must listen somewhere (else: nowhere at all, a client)."""
    socks = listening(pid)
    if not listens:
        assert not socks, f"{name} (pid {pid}), a Zenoh client, listens: {socks}"
    assert socks or not listens, f"{name} (pid {pid}) listens nowhere: the check saw nothing"
    open_to_others = [s for s in socks if not ipaddress.ip_address(s[1]).is_loopback]
    assert not open_to_others, f"{name} listens beyond loopback: {open_to_others}"
    return socks


def _until(pred, timeout_s: float = 30.0):  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        v = pred()
        if v:
            return v
        time.sleep(0.1)
    raise AssertionError("timed out")


@pytest.mark.parametrize("router", [False, True], ids=["mesh", "router"])
def test_every_process_of_hil_up_listens_on_loopback_only(router: bool, tmp_path: Path) -> None:
    args = ["--router", loopback_endpoint()] if router else []
    proc = hil_up(str(SINGLE_JOINT), "--duration", "600", "--out", str(tmp_path), *args)
    q = lines_of(proc)
    pids: dict[str, int] = {}
    seen: list[str] = []
    try:
        deadline = time.monotonic() + UP_TIMEOUT_S
        while (line := q.get(timeout=max(deadline - time.monotonic(), 0.1))) != "hil up: pc ready":
            assert line is not None, "\n".join(seen)
            seen.append(line)
            if m := re.match(r"hil up: started (\S+) pid (\d+)", line):
                pids[m.group(1)] = int(m.group(2))
        expected = {"plant", "boards/rig", "pc"} | ({"router"} if router else set())
        assert set(pids) == expected, seen
        for name, pid in [*pids.items(), ("supervisor", proc.pid)]:
            # in the mesh every process listens (loopback); through a router only the router
            assert_loopback_only(name, pid, listens=not router or name == "router")
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=UP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def test_hil_node_and_hil_router_default_to_loopback() -> None:
    node = subprocess.Popen(
        [sys.executable, "-m", "hil.cli", "node", "plant", "--config", str(SINGLE_JOINT)],
        cwd=ROOT, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        socks = _until(lambda: listening(node.pid))  # waits for tick 0 that never comes
        assert_loopback_only("hil node plant", node.pid)
        assert all(s[0].startswith("tcp") for s in socks), socks
    finally:
        node.terminate()
        node.wait(timeout=30)
    from hil.cli import app

    router = typer.main.get_command(app).commands["router"]  # type: ignore[attr-defined]
    listen = next(p for p in router.params if p.name == "listen")
    assert list(listen.default) == ["tcp/127.0.0.1:7447"]  # (7447 may be taken here: not run)
    from hil.runtime.router import DEFAULT_ROUTER

    assert DEFAULT_ROUTER == "tcp/127.0.0.1:7447"


def test_hil_up_with_access_control_and_mtls_matches_inprocess(tmp_path: Path) -> None:
    make_certs(tmp_path / "certs", names=("router", "node"))
    (tmp_path / "zenoh_users.txt").write_text(
        "plant:pw-plant\nboards:pw-boards\npc:pw-pc\nsupervisor:pw-supervisor\n"
    )
    router = loopback_endpoint().replace("tcp/", "tls/")
    scenario = {
        "extends": str(SINGLE_JOINT),
        "deploy": {"router": router},
        "zenoh": {
            "access_control": {"enabled": True, "users_file": "zenoh_users.txt"},
            "tls": {
                "root_ca_certificate": "certs/ca.pem",
                "listen_certificate": "certs/router.pem",
                "listen_private_key": "certs/router.key",
                "connect_certificate": "certs/node.pem",
                "connect_private_key": "certs/node.key",
            },
        },
    }
    cfg = tmp_path / "secure.yaml"
    cfg.write_text(yaml.safe_dump(scenario))
    out = tmp_path / "out"
    proc = hil_up(str(cfg), "--duration", "0.3", "--out", str(out))
    text, _ = proc.communicate(timeout=UP_TIMEOUT_S)
    assert proc.returncode == 0, text
    assert re.search(r"router \| router \S+ listening on " + re.escape(router), text), text
    assert "router: access control on" in text, text
    assert re.search(r"commands \(can/\*/pc\): only pc\n", text), text
    assert re.search(r"status \(can/\*/boards\): only boards\n", text), text
    assert "router: mutual TLS on tls/ endpoints" in text, text
    metrics = json.loads((out / "metrics.json").read_text())
    ref = run_scenario(load_scenario(SINGLE_JOINT, duration_s=0.3))
    assert metrics["trace_sha256"] == ref.trace.sha256


def test_security_config_errors_name_the_field_and_the_file(tmp_path: Path) -> None:
    def write(zenoh: dict, deploy: dict | None = None) -> Path:  # type: ignore[type-arg]
        p = tmp_path / "bad.yaml"
        doc = {
            "extends": str(SINGLE_JOINT),
            "zenoh": zenoh,
            **({"deploy": deploy} if deploy else {}),
        }
        p.write_text(yaml.safe_dump(doc))
        return p

    from bus.errors import ConfigError

    p = write({"tls": {"root_ca_certificate": "certs/missing.pem"}})
    with pytest.raises(
        ConfigError,
        match=r"bad\.yaml: zenoh\.tls\.root_ca_certificate: .*missing\.pem does not exist",
    ):
        load_scenario(p)
    p = write({"access_control": {"enabled": True, "users_file": "nope.txt"}})
    with pytest.raises(
        ConfigError,
        match=r"bad\.yaml: zenoh\.access_control\.users_file: .*nope\.txt does not exist",
    ):
        load_scenario(p)
    (tmp_path / "u.txt").write_text("pc:x\n")
    p = write({"access_control": {"enabled": True, "users_file": "u.txt", "users": {"plnt": "p"}}})
    with pytest.raises(ConfigError, match=r"bad\.yaml.*\n.*zenoh\.access_control\.users\.plnt"):
        load_scenario(p)
    make_certs(tmp_path / "c", names=("router",))
    p = write({"tls": {"root_ca_certificate": "c/ca.pem"}}, {"router": "tcp/127.0.0.1:7447"})
    with pytest.raises(
        ConfigError, match=r"deploy\.router: tcp/127\.0\.0\.1:7447 is a plain tcp/ endpoint"
    ):
        load_scenario(p)
    from hil.runtime.multiprocess import run_multiprocess

    s = load_scenario(write({"access_control": {"enabled": True, "users_file": "u.txt"}}))
    with pytest.raises(ConfigError, match="enforced by a Zenoh router"):
        run_multiprocess(s)  # a mesh would bypass the rules: refused before anything starts
