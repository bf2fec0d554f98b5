"""Fixtures of the Docker tests (``test_docker_deploy.py``, ``test_docker_faults.py``): the
image, built once per test session by ``make docker-image`` (a Debian base made by
debootstrap, the project from a wheelhouse made on the host; nothing pulled), and
:class:`Deployment`, one ``docker compose`` project of a compose file with its own name and
ports, taken down at the end of the test that made it, also when it fails. Skips where no
Docker engine answers.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from bus.zenoh.session import free_tcp_port

ROOT = Path(__file__).resolve().parents[2]
QUICK_REPORT_TIMEOUT_S = 1200.0


@pytest.fixture(scope="session")
def quick_report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``hil report --quick``'s folder, run once per test session through the CLI: the report
    tests read it, and so do the Bode and holding tests (its ``fig4a/`` and ``fig4bc/`` are
    those experiments' own output folders)."""
    from typer.testing import CliRunner

    from hil.cli import app

    out = tmp_path_factory.mktemp("report")
    r = CliRunner().invoke(app, ["report", "--quick", "--out", str(out)])
    assert r.exit_code == 0, r.output + repr(r.exception)
    return out


RUN_TIMEOUT_S = 600.0
"""Far above a healthy run (image start, imports, the run): a hang fails, never stalls."""


def _compose_command() -> list[str] | None:
    for cmd in (["docker", "compose"], ["docker-compose"]):
        if shutil.which(cmd[0]) is None:
            continue
        ok = subprocess.run([*cmd, "version"], capture_output=True, timeout=30)
        if ok.returncode == 0:
            return cmd
    return None


def _no_engine() -> str | None:
    """Why Docker cannot run here (None: it can)."""
    if shutil.which("docker") is None:
        return "no docker client on PATH"
    info = subprocess.run(["docker", "info"], capture_output=True, text=True, timeout=60)
    if info.returncode != 0:
        return f"no Docker engine answers (docker info: {info.stderr.strip()[:200]})"
    if _compose_command() is None:
        return "neither `docker compose` nor `docker-compose` runs"
    return None


@pytest.fixture(scope="session")
def image() -> str:
    """humanoid-hil:latest, built by ``make docker-image`` (cached base and wheelhouse)."""
    reason = _no_engine()
    if reason:
        pytest.skip(f"Docker deployment test skipped: {reason}")
    t0 = time.perf_counter()
    build = subprocess.run(
        ["make", "docker-image"], cwd=ROOT, capture_output=True, text=True, timeout=3600
    )
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    print(f"make docker-image: {time.perf_counter() - t0:.1f} s")
    return "humanoid-hil:latest"


class Deployment:
    """One ``docker compose`` project of a compose file, with its own name and ports."""

    def __init__(
        self, compose_file: str, out: Path, duration: float, env: dict[str, str] | None = None
    ) -> None:
        self.project = f"hiltest{uuid.uuid4().hex[:8]}"
        self.network = f"{self.project}_hil"
        cmd = _compose_command()
        assert cmd is not None
        self.base = [*cmd, "-p", self.project, "-f", str(ROOT / "docker" / compose_file)]
        self.web_port = free_tcp_port()
        self.env = dict(
            os.environ,
            HIL_OUT=str(out),
            HIL_DURATION=str(duration),
            HIL_WEB_PORT=str(self.web_port),
            HIL_GRPC_PORT=str(free_tcp_port()),
            **(env or {}),
        )

    def run(self, *args: str, check: bool = True) -> str:
        r = subprocess.run(
            [*self.base, *args], env=self.env, capture_output=True, text=True, timeout=600
        )
        if check:
            assert r.returncode == 0, f"{' '.join(args)}: {r.stdout[-2000:]}{r.stderr[-2000:]}"
        return r.stdout

    def containers(self) -> dict[str, dict]:  # type: ignore[type-arg]
        """The project's containers by service (``docker inspect``)."""
        ids = subprocess.run(
            ["docker", "ps", "-aq", "--filter", f"label=com.docker.compose.project={self.project}"],
            capture_output=True, text=True, check=True,
        ).stdout.split()  # fmt: skip
        if not ids:
            return {}
        found = json.loads(
            subprocess.run(
                ["docker", "inspect", *ids], capture_output=True, text=True, check=True
            ).stdout
        )
        return {c["Config"]["Labels"]["com.docker.compose.service"]: c for c in found}

    def logs(self) -> str:
        return self.run("logs", "--no-color", check=False)[-6000:]

    def log(self, service: str) -> str:
        """One service's whole log."""
        return self.run("logs", "--no-color", service, check=False)

    def docker(self, *args: str) -> None:
        """``docker ARGS`` (e.g. ``kill``, ``network disconnect``), which must succeed."""
        r = subprocess.run(["docker", *args], capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, f"docker {' '.join(args)}: {r.stderr}"

    def wait_ticking(self, nodes: tuple[str, ...], timeout_s: float = RUN_TIMEOUT_S) -> None:
        """Until the supervisor's status lines show hashed ticks (the run is under way);
        fails when one of ``nodes`` stops running first."""
        deadline = time.monotonic() + timeout_s
        while not re.search(r"status: t\s+[0-9.]*[1-9]", self.log("supervisor")):
            c = self.containers()
            assert all(c[s]["State"]["Status"] == "running" for s in nodes), self.logs()
            assert time.monotonic() < deadline, self.logs()
            time.sleep(0.5)

    def wait_exited(self, services: tuple[str, ...], timeout_s: float) -> dict[str, int]:
        """Until every one of ``services`` has exited; their exit codes. A hang fails."""
        deadline = time.monotonic() + timeout_s
        while True:
            c = self.containers()
            if all(c[s]["State"]["Status"] == "exited" for s in services):
                return {s: c[s]["State"]["ExitCode"] for s in services}
            assert time.monotonic() < deadline, (
                f"still running after {timeout_s:g} s\n{self.logs()}"
            )
            time.sleep(0.5)

    def down(self) -> None:
        self.run("down", "--volumes", "--remove-orphans", "--timeout", "5", check=False)


@pytest.fixture
def deploy(request: pytest.FixtureRequest, image: str) -> Iterator[Callable[..., Deployment]]:
    """Makes a :class:`Deployment`; every one made is taken down at the end, also when the
    test fails."""

    def make(
        compose_file: str, out: Path, duration: float, env: dict[str, str] | None = None
    ) -> Deployment:
        d = Deployment(compose_file, out, duration, env)
        request.addfinalizer(d.down)
        return d

    yield make
