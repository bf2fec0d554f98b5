"""``hil``: the lab bench's command line."""

from __future__ import annotations

import json
import math
from enum import Enum
from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.table import Table

from bus.errors import ConfigError, HilError

app = typer.Typer(add_completion=False, no_args_is_help=True, help=__doc__)
experiment = typer.Typer(no_args_is_help=True, help="The paper's experiments.")
app.add_typer(experiment, name="experiment")
console = Console()
SCENARIO_DIR = Path(__file__).resolve().parent.parent / "configs" / "scenarios"


class Runtime(str, Enum):
    inprocess = "inprocess"
    multiprocess = "multiprocess"


class InProcessCan(str, Enum):
    memory = "memory"
    virtual = "virtual"


class Clock(str, Enum):
    lockstep = "lockstep"
    realtime = "realtime"


class CanLogFormat(str, Enum):
    log = "log"
    asc = "asc"
    blf = "blf"


class Rerun(str, Enum):
    none = "none"
    save = "save"
    spawn = "spawn"
    serve = "serve"


class Ghost(str, Enum):
    staged = "staged"
    kinematic = "kinematic"


def _fail(e: HilError) -> None:
    console.print(f"[bold red]error:[/] {e}")
    raise typer.Exit(2)


def summary_table(title: str, rows: dict[str, Any]) -> Table:
    t = Table(title=title, show_header=False)
    for k, v in rows.items():
        t.add_row(k, f"{v:.6g}" if isinstance(v, float) else str(v))
    return t


def _as_built(value: str | None) -> int | str | None:
    """``--as-built``: a seed, or ``off`` (BadParameter for anything else)."""
    if value is None or value == "off":
        return value
    try:
        return int(value)
    except ValueError:
        raise typer.BadParameter(f"{value!r}: give an as-built seed (an integer) or off") from None


AS_BUILT_HELP = "the robot as built: a seed of plant.as_built, or off (default: the file's)"


@app.command()
def run(
    config: Path = typer.Argument(..., help="scenario YAML, e.g. configs/single_joint.yaml"),
    runtime: Runtime = typer.Option(Runtime.inprocess, help="runtime"),
    clock: Clock | None = typer.Option(
        None,
        help="lockstep (deterministic, the default) or realtime (paced to the wall clock; "
        "needed by pc.controller external) (default: the file's clock)",
    ),
    duration: float | None = typer.Option(None, help="simulated seconds (default: the file's)"),
    seed: int | None = typer.Option(None, help="run seed (default: the file's)"),
    as_built: str | None = typer.Option(None, help=AS_BUILT_HELP),
    out: Path = typer.Option(Path("out/run"), help="output folder"),
    rerun: Rerun = typer.Option(Rerun.none, help="telemetry: none, save (.rrd), spawn, serve"),
    can: InProcessCan | None = typer.Option(
        None,
        help="in-process CAN bus: memory (default), or python-can's virtual (default: the "
        "file's interface, else memory)",
    ),
    can_log: Path | None = typer.Option(
        None, help="capture every bus's traffic to DIR/<bus>.<format> (python-can's writers)"
    ),
    can_log_format: CanLogFormat = typer.Option(
        CanLogFormat.log, help="capture format: log (candump), asc or blf (Vector)"
    ),
    rerun_3d_hz: float | None = typer.Option(
        None, help="3D frames per simulated second (default: the file's telemetry.rate_3d_hz)"
    ),
    rerun_plot_hz: float | None = typer.Option(
        None, help="plotted samples per simulated second; 0: every tick (default: the file's)"
    ),
    rerun_ghost: Ghost | None = typer.Option(None, help="the ghost's estimator"),
) -> None:
    """Run a scenario (any robot and controller); writes OUT/metrics.json (and
    OUT/recording.rrd with --rerun save; --rerun serve prints the viewer's URL and keeps
    serving after the run until Ctrl-C). With an external PC (pc.controller external) it
    writes OUT/external.json first: where your program connects its hil_zenoh buses."""
    from hil.runtime import load_scenario, run_scenario, scenario_metrics

    try:
        ov = _overrides(duration, seed, as_built)
        if clock is not None:
            ov["clock"] = clock.value
        if can_log is not None:
            ov["can_log"] = {"folder": str(can_log), "format": can_log_format.value}
        scenario = load_scenario(config, **ov)
        scenario = _telemetry(scenario, rerun_3d_hz, rerun_plot_hz, rerun_ghost)
        result = run_scenario(
            scenario,
            runtime=runtime.value,
            out_dir=out,
            rerun=rerun.value,
            can_interface=None if can is None else can.value,
        )
        m = result.write(out, scenario_metrics(result, scenario))
    except HilError as e:
        _fail(e)
        return
    if scenario.pc.controller == "whole_body":
        console.print(summary_table(f"hil run {config}", body_rows(m)))
        console.print(
            f"wrote {out / 'metrics.json'}"
            + (f" and {out / 'recording.rrd'}" if rerun == Rerun.save else "")
        )
        _keep_serving(rerun)
        return
    rows = {
        k: m[k] for k in ("runtime", "seed", "sim_time_s", "wall_time_s", "rtf", "trace_sha256")
    }
    for joint, v in m.get("rms_torque_error_nm", {}).items():
        rows[f"rms torque error {joint} (N·m)"] = v
    for joint, v in m.get("rms_position_error_rad", {}).items():
        rows[f"rms position error {joint} (rad)"] = v
    for joint, f in m["faults"].items():
        rows[f"faults raised {joint}"] = ", ".join(f["ever"]) or "none"
    if "bus_load_median" in m:
        rows["bus load (median)"] = m["bus_load_median"]
    rows.update(realtime_rows(m))
    console.print(summary_table(f"hil run {config}", rows))
    console.print(
        f"wrote {out / 'metrics.json'}"
        + (f" and {out / 'recording.rrd'}" if rerun == Rerun.save else "")
    )
    _keep_serving(rerun)


def _telemetry(
    scenario: Any, rate_3d_hz: float | None, plot_hz: float | None, ghost: Ghost | None
) -> Any:
    """``scenario`` with the command line's telemetry options (None: the file's)."""
    changes: dict[str, Any] = {}
    if rate_3d_hz is not None:
        changes["rate_3d_hz"] = rate_3d_hz
    if plot_hz is not None:
        changes["plot_hz"] = plot_hz or None  # 0: every tick
    if ghost is not None:
        changes["ghost"] = ghost.value
    return scenario.with_telemetry(**changes) if changes else scenario


def _keep_serving(rerun: Rerun) -> None:
    """After a ``--rerun serve`` run: keep the viewer's server up until Ctrl-C."""
    if rerun != Rerun.serve:
        return
    from hil.telemetry import serve_until_interrupted, serving_urls

    for url in serving_urls():
        console.print(f"serving the recording at {url} — Ctrl-C to stop")
    serve_until_interrupted()


@app.command()
def view(
    recording: Path = typer.Argument(..., help="a saved recording, e.g. out/run/recording.rrd"),
    web: bool = typer.Option(False, help="serve it to a browser instead of a native viewer"),
    web_port: int = typer.Option(9090, help="--web: the web viewer's port"),
) -> None:
    """Open a saved Rerun recording (its blueprint included) in Rerun's viewer."""
    import shutil
    import subprocess
    import sys

    if not recording.is_file():
        _fail(ConfigError(f"{recording}: no such recording"))
        return
    exe = shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which("rerun")
    if exe is None:
        _fail(ConfigError("the rerun viewer is not installed (pip install rerun-sdk)"))
        return
    args = [exe, str(recording)]
    if web:
        args += ["--web-viewer", "--web-viewer-port", str(web_port)]
        console.print(f"serving {recording} to a browser (rerun prints the URL) — Ctrl-C to stop")
    try:
        code = subprocess.call(args)
    except KeyboardInterrupt:
        code = 0
    raise typer.Exit(code)


def realtime_rows(m: dict[str, Any]) -> dict[str, Any]:
    """The summary rows of a real-time run's ``realtime`` figures (none in lockstep)."""
    rt = m.get("realtime")
    if not rt:
        return {}
    j = rt["jitter_us"]
    rows: dict[str, Any] = {
        "achieved rate (Hz)": rt["achieved_rate_hz"],
        "deadline misses": f"{rt['deadline_misses']} of {rt['ticks']} ticks "
        f"({100 * rt['deadline_miss_rate']:.2f} %), slip {rt['slip_s']:.3f} s",
        "tick jitter p50 / p99 / max (µs)": f"{j['p50']:.0f} / {j['p99']:.0f} / {j['max']:.0f}",
        "overrun p50 / max (µs)": f"{rt['overrun_us']['p50']:.0f} / {rt['overrun_us']['max']:.0f}",
        "late frames": rt["late_frames_total"],
    }
    for node, n in (rt.get("nodes") or {}).items():
        if n.get("ticks_skipped"):
            rows[f"{node}: ticks skipped"] = n["ticks_skipped"]
    for bus, c in (m.get("external") or {}).items():
        rows[f"external {bus}: in / out / rejected"] = (
            f"{c['frames_in']} / {c['frames_out']} / {c['rejected']}"
        )
    return rows


def _fmt(x: Any, unit: str = "") -> str:
    if x is None:
        return "—"
    return (f"{x:.4g}" if isinstance(x, float) else str(x)) + (f" {unit}" if unit else "")


def _bound_cell(b: dict[str, Any]) -> str:
    return f"{_fmt(b['value'])} ≤ {b['bound']:g}: {'ok' if b['ok'] else 'NOT MET'}"


def body_rows(m: dict[str, Any]) -> dict[str, Any]:
    """The rows of a whole-body run's summary table (from its metrics.json dict)."""
    rows: dict[str, Any] = {
        k: m[k]
        for k in ("scenario", "runtime", "seed", "sim_time_s", "wall_time_s", "rtf")
        if k in m
    }
    rows["fell"] = f"yes, at {m['fell_at_s']:.3f} s" if m["fell"] else "no"
    for k, b in m["within_bounds"].items():
        rows[k] = _bound_cell(b)
    est = m["estimators"]
    for name in ("staged", "kinematic"):
        e = est[name]
        loop = " (in loop)" if est["in_loop"] == name else ""
        rows[f"{name}{loop} base pos / vel RMS"] = (
            f"{_fmt(e['base_position_rms_m'], 'm')} / {_fmt(e['base_velocity_rms_m_s'], 'm/s')}"
        )
        rows[f"{name}{loop} yaw / CoM z RMS"] = (
            f"{_fmt(e['yaw_rms_rad'], 'rad')} / {_fmt(e['com_height_rms_m'], 'm')}"
        )
    for foot, f in (m.get("feet") or {}).items():
        if f.get("contact_ticks"):
            rows[f"{foot} max tilt / CoP reach"] = (
                f"{math.degrees(f['max_tilt_rad']):.2f}° / {f['cop_reach_max']:.2f} of the border"
            )
    for k in ("wbc_solve_ms", "estimator_ms"):
        t = m.get(k)
        rows[f"{k} median / p99"] = "—" if t is None else f"{t['median']:.3f} / {t['p99']:.3f}"
    rows["qp_failures"] = m["qp_failures"]
    rows.update(realtime_rows(m))
    rows["trace_sha256"] = m["trace_sha256"]
    rows["passed"] = m["passed"]
    return rows


def _sweep_one(job: tuple[str, str, dict[str, Any], str]) -> dict[str, Any]:
    """One scenario of ``hil scenarios`` (in a spawned process): its metrics, or its error."""
    from hil.runtime import run_file

    path, out, overrides, runtime = job
    try:
        return run_file(path, Path(out), runtime=runtime, **overrides)
    except Exception as e:  # a broken scenario is reported, the sweep goes on
        return {"error": f"{type(e).__name__}: {e}"}


def sweep_row(m: dict[str, Any]) -> dict[str, Any]:
    """One scenario's line of ``summary.json``."""
    if "error" in m:
        return {"error": m["error"], "passed": False}
    est = m["estimators"]
    return {
        "fell": m["fell"],
        "fell_at_s": m["fell_at_s"],
        "passed": m["passed"],
        "within_bounds": m["within_bounds"],
        "estimators": {
            "in_loop": est["in_loop"],
            **{
                n: {k: est[n][k] for k in ("base_position_rms_m", "yaw_rms_rad")}
                for n in ("staged", "kinematic")
            },
        },
        "qp_failures": m["qp_failures"],
        "rtf": m["rtf"],
        "trace_sha256": m["trace_sha256"],
    }


def _vs_bound(b: dict[str, Any]) -> str:
    return f"{_fmt(b['value'])}/{b['bound']:g}" + ("" if b["ok"] else " ✗")


def _est_cell(e: dict[str, Any], n: str) -> str:
    mark = "*" if e["in_loop"] == n else ""
    return f"{_fmt(e[n]['base_position_rms_m'])}/{_fmt(e[n]['yaw_rms_rad'])}{mark}"


def sweep_table(summary: dict[str, dict[str, Any]]) -> Table:
    t = Table(title="whole-body scenarios")
    cols = ("scenario", "fell", "CoM RMS", "torso RMS", "foot slip", "staged pos/yaw",
            "kinematic pos/yaw", "passed")  # fmt: skip
    for c in cols:
        t.add_column(c)
    for name, r in summary.items():
        if "error" in r:
            t.add_row(name, "error", r["error"][:60], "", "", "", "", "False")
            continue
        b, e = r["within_bounds"], r["estimators"]
        fell = f"at {r['fell_at_s']:.2f} s" if r["fell"] else "no"
        t.add_row(
            name,
            fell,
            *(
                _vs_bound(b[k])
                for k in ("com_rms_error_m", "torso_rms_error_rad", "max_foot_slip_m")
            ),
            _est_cell(e, "staged"),
            _est_cell(e, "kinematic"),
            str(r["passed"]),
        )
    t.caption = "value/bound (m, rad, m; ✗ not met); estimators RMS m/rad, * in the loop"
    return t


@app.command()
def scenarios(
    out: Path = typer.Option(Path("out/scenarios"), help="output folder"),
    duration: float | None = typer.Option(None, help="simulated seconds (default: each file's)"),
    seed: int | None = typer.Option(None, help="run seed (default: each file's)"),
    jobs: int = typer.Option(2, min=1, help="scenarios run at once (spawned processes)"),
    only: list[str] = typer.Option([], help="scenario file stem(s) to run (default: all)"),
    folder: Path = typer.Option(SCENARIO_DIR, "--dir", help="scenario folder"),
    as_built: list[str] = typer.Option(
        [],
        help="the robot as built: seed(s) of plant.as_built or off; several run every "
        "scenario on each robot, named <scenario>@<value> (default: each file's)",
    ),
) -> None:
    """Run every whole-body scenario of DIR (but defaults.yaml); OUT/<name>/metrics.json and
    OUT/summary.json (fell, passed, errors against bounds, the estimators side by side).
    Exit status 1 when any scenario errored (it is still in the summary, with its error)."""
    from hil.experiments.common import parallel_map, write_json
    from hil.paper_claims import paper_claims
    from hil.runtime.result import json_safe

    files = sorted(p for p in folder.glob("*.yaml") if p.name != "defaults.yaml")
    if only:
        files = [p for p in files if p.stem in set(only)]
        missing = sorted(set(only) - {p.stem for p in files})
        if missing:
            _fail(HilError(f"{folder}: no scenario file(s) {missing}"))
            return
    if not files:
        _fail(HilError(f"{folder}: no scenario files"))
        return
    robots: list[str | None] = list(as_built) or [None]
    several = len(robots) > 1
    runs = [(p, ab, f"{p.stem}@{ab}" if several else p.stem) for ab in robots for p in files]
    jobs_ = [
        (str(p), str(out / name), _overrides(duration, seed, ab), "inprocess")
        for p, ab, name in runs
    ]
    results = parallel_map(_sweep_one, jobs_, workers=jobs)
    summary = {name: sweep_row(m) for (_, _, name), m in zip(runs, results, strict=True)}
    write_json(out / "summary.json", json_safe(summary))
    console.print(sweep_table(summary))
    n_pass = sum(bool(r["passed"]) for r in summary.values())
    console.print(f"{n_pass}/{len(summary)} passed; wrote {out / 'summary.json'}")
    by_robot = {
        ab: paper_claims({p.stem: m for (p, a, _), m in zip(runs, results, strict=True) if a == ab})
        for ab in robots
    }
    all_claims = {f"as_built={ab}": c for ab, c in by_robot.items() if c}
    claims = by_robot[robots[0]] if not several else {}
    if several and all_claims:
        write_json(out / "paper_claims.json", json_safe(all_claims))
        console.print(f"wrote {out / 'paper_claims.json'} (one set of claims per robot)")
    if claims:
        write_json(out / "paper_claims.json", json_safe(claims))
        for key, c in claims.items():
            a, b = (v for k, v in c.items() if k not in ("holds", "metric", "ratio", "feet"))
            verdict = "holds" if c["holds"] else "does NOT hold"
            console.print(f"{key}: {c['metric']}: {a:.4g} vs {b:.4g} -> {verdict}")
            if "feet" in c:
                f = c["feet"]
                console.print(
                    f"  feet: max tilt {f['max_tilt_deg']:.2f} deg, CoP reach "
                    f"{f['cop_reach_max']:.2f} of the border"
                    f"{'' if f['feet_at_border'] else ' (never at the border)'}"
                )
        console.print(f"wrote {out / 'paper_claims.json'}")
    errored = {name: r["error"] for name, r in summary.items() if "error" in r}
    for name, error in errored.items():
        console.print(f"[red]error[/red] {name}: {error}")
    if errored:  # a sweep with a scenario that did not run is not a result
        console.print(f"{len(errored)}/{len(summary)} scenario(s) errored: exit 1")
        raise typer.Exit(1)


PEER_TIMEOUT_HELP = "s a node waits for a peer before failing (default: deploy.peer_timeout_s)"


@app.command()
def node(
    role: str = typer.Argument(
        ..., help="plant, boards/<bus> or pc (whole body: plant, boards, pc)"
    ),
    config: Path = typer.Option(..., help="scenario YAML (the same file for every node)"),
    connect: list[str] = typer.Option([], help="Zenoh endpoint(s) to connect to"),
    listen: list[str] = typer.Option([], help="Zenoh endpoint(s) to listen on"),
    duration: float | None = typer.Option(
        None, envvar="HIL_DURATION", help="simulated seconds (same for all nodes)"
    ),
    seed: int | None = typer.Option(None, envvar="HIL_SEED", help="run seed (same for all nodes)"),
    client: bool = typer.Option(
        False, help="join as a Zenoh client (through the router --connect names), not a peer"
    ),
    clock: Clock | None = typer.Option(
        None, envvar="HIL_CLOCK", help="lockstep or realtime (default: the file's; same for all)"
    ),
    peer_timeout: float | None = typer.Option(
        None, envvar="HIL_PEER_TIMEOUT_S", help=PEER_TIMEOUT_HELP
    ),
) -> None:
    """Run one node of the multi-process runtime (one container each in docker compose)."""
    from bus.clock import TickClock
    from hil.runtime.node_main import run_node

    try:
        s = _deployed(config, duration, seed, clock, peer_timeout)
        ticks = TickClock(s.rates.control_hz).ticks_for(s.duration_s)
        code = run_node(
            role,
            s,
            ticks,
            listen=tuple(listen),
            connect=tuple(connect),
            mode="client" if client else "peer",
        )
    except HilError as e:
        _fail(e)
        return
    raise typer.Exit(code)


@app.command()
def supervise(
    config: Path = typer.Argument(..., help="scenario YAML (the nodes' file)"),
    connect: list[str] = typer.Option([], help="Zenoh endpoint(s), e.g. the router"),
    listen: list[str] = typer.Option([], help="Zenoh endpoint(s) to listen on"),
    duration: float | None = typer.Option(None, envvar="HIL_DURATION"),
    seed: int | None = typer.Option(None, envvar="HIL_SEED"),
    out: Path = typer.Option(Path("out/run")),
    rerun: Rerun = typer.Option(Rerun.none),
    client: bool = typer.Option(False, help="join as a Zenoh client (through a router)"),
    clock: Clock | None = typer.Option(None, envvar="HIL_CLOCK", help="as the nodes'"),
    peer_timeout: float | None = typer.Option(
        None, envvar="HIL_PEER_TIMEOUT_S", help=PEER_TIMEOUT_HELP
    ),
    save_trace: bool = typer.Option(
        False, envvar="HIL_SAVE_TRACE", help="also write the trace's columns to OUT/trace.npz"
    ),
) -> None:
    """Supervise nodes started with ``hil node``: release tick 0, hash, write metrics.json."""
    from hil.runtime import scenario_metrics
    from hil.runtime.multiprocess import supervise_external
    from hil.up import StatusLines

    try:
        s = _deployed(config, duration, seed, clock, peer_timeout)
        r = supervise_external(
            s,
            listen=tuple(listen),
            connect=tuple(connect),
            out_dir=out,
            rerun=rerun.value,
            mode="client" if client else "peer",
            monitor=StatusLines(console, s),
        )
        m = r.write(out, metrics=scenario_metrics(r, s))
        if save_trace:
            r.save_trace(out)
    except HilError as e:
        _fail(e)
        return
    console.print(
        summary_table(
            f"hil supervise {config}", {k: m[k] for k in ("sim_time_s", "rtf", "trace_sha256")}
        )
    )
    _keep_serving(rerun)


class BoardProcesses(str, Enum):
    per_bus = "per_bus"
    grouped = "grouped"


@app.command()
def up(
    config: Path = typer.Argument(..., help="scenario YAML, e.g. configs/single_joint.yaml"),
    clock: Clock | None = typer.Option(None, help="lockstep or realtime (default: the file's)"),
    duration: float | None = typer.Option(None, help="simulated seconds (default: the file's)"),
    seed: int | None = typer.Option(None, help="run seed (default: the file's)"),
    out: Path = typer.Option(Path("out/up"), help="output folder"),
    rerun: Rerun = typer.Option(Rerun.none, help="telemetry: none, save (.rrd), spawn, serve"),
    router: str | None = typer.Option(
        None, help="start a Zenoh router on this endpoint (default: the file's deploy.router)"
    ),
    boards: BoardProcesses | None = typer.Option(
        None, help="board-host processes: per_bus or grouped (default: the file's deploy.boards)"
    ),
    peer_timeout: float | None = typer.Option(None, help=PEER_TIMEOUT_HELP),
) -> None:
    """The whole system as OS processes on this machine (docker-compose style): a Zenoh
    router when the scenario names one, the plant, the board hosts, the PC, the supervisor
    (trace, telemetry). Output prefixed by process, a health handshake before tick 0, a
    live status line; Ctrl-C stops everything; exit 1 naming the node when one fails."""
    from hil.runtime import load_scenario, scenario_metrics, with_clock
    from hil.up import up as run_up

    try:
        s = with_clock(load_scenario(config, **_overrides(duration, seed)), _clock(clock))
        s = _with_deploy(s, router=router, boards=boards, peer_timeout_s=peer_timeout)
        result = run_up(s, console, out_dir=out, rerun=rerun.value)
        m = result.write(out, scenario_metrics(result, s))
    except KeyboardInterrupt:
        console.print("hil up: stopped (interrupted); every process stopped")
        raise typer.Exit(130) from None
    except HilError as e:
        console.print(f"[bold red]hil up failed:[/] {e}", highlight=False, soft_wrap=True)
        raise typer.Exit(1) from None
    keys_: tuple[str, ...] = ("sim_time_s", "wall_time_s", "rtf", "trace_sha256")
    rows: dict[str, Any] = {k: m[k] for k in keys_ if k in m}
    rows.update(realtime_rows(m))
    console.print(summary_table(f"hil up {config}", rows))
    console.print(f"wrote {out / 'metrics.json'}")
    _keep_serving(rerun)


def _clock(clock: Clock | None) -> Any:
    return None if clock is None else clock.value


@app.command()
def router(
    listen: list[str] = typer.Option(
        ["tcp/127.0.0.1:7447"], help="endpoint(s) to listen on, e.g. tcp/0.0.0.0:7447"
    ),
    connect: list[str] = typer.Option([], help="other routers to connect to"),
    config: Path | None = typer.Option(
        None, help="scenario YAML: enforce its zenoh.access_control, serve its zenoh.tls"
    ),
) -> None:
    """A Zenoh router (a session in router mode, multicast scouting off): the hub the nodes
    of a deployment join as clients. Runs until Ctrl-C or SIGTERM."""
    from hil.runtime import load_scenario
    from hil.runtime.router import run_router

    try:
        zcfg = load_scenario(config).zenoh if config is not None else None
        run_router(listen, connect=connect, zenoh=zcfg)
    except HilError as e:
        _fail(e)


@app.command()
def certs(
    out: Path = typer.Option(..., help="folder for ca.pem, ca.key, <name>.pem, <name>.key"),
    name: list[str] = typer.Option(
        ["router", "node"], help="one certificate (and common name) per --name"
    ),
    host: list[str] = typer.Option(
        ["localhost", "127.0.0.1", "router"],
        help="host names / addresses the certificates are valid for (the router's, as the "
        "nodes connect to it)",
    ),
    days: int = typer.Option(365, help="validity, days"),
) -> None:
    """Make a private CA and TLS certificates for zenoh.tls (with the openssl tool)."""
    from hil.certs import make_certs

    try:
        files = make_certs(out, names=name, hosts=host, days=days)
    except HilError as e:
        _fail(e)
        return
    for k, v in files.items():
        console.print(f"{k:>12}: {v}", highlight=False)


def _with_deploy(s: Any, **changes: Any) -> Any:
    """``s`` with the ``deploy`` fields given (not None) replaced, validated (ConfigError)."""
    from pydantic import ValidationError

    from hil.deploy_config import DeployConfig

    changes = {k: getattr(v, "value", v) for k, v in changes.items() if v is not None}
    if not changes:
        return s
    try:
        deploy = DeployConfig.model_validate({**s.deploy.model_dump(), **changes})
    except ValidationError as e:
        raise ConfigError(f"deploy: {e}") from e
    return s.model_copy(update={"deploy": deploy})


def _deployed(
    config: Path,
    duration: float | None,
    seed: int | None,
    clock: Clock | None,
    peer_timeout: float | None,
) -> Any:
    """The scenario a node or the supervisor runs: the file with the overrides every process
    of a deployment must share (duration, seed, clock, peer timeout)."""
    from hil.runtime import load_scenario, with_clock

    s = with_clock(load_scenario(config, **_overrides(duration, seed)), _clock(clock))
    return _with_deploy(s, peer_timeout_s=peer_timeout)


def _overrides(
    duration: float | None, seed: int | None, as_built: str | None = None
) -> dict[str, Any]:
    o: dict[str, Any] = {}
    ab = _as_built(as_built)
    if ab is not None:
        o["as_built"] = ab
    if duration is not None:
        o["duration_s"] = duration
    if seed is not None:
        o["seed"] = seed
    return o


@experiment.command("bode")
def bode_cmd(
    out: Path = typer.Option(Path("out/bode")),
    quick: bool = typer.Option(False, help="fewer frequencies and periods"),
) -> None:
    """Closed-loop torque frequency response τ/τ_ref (paper Fig. 4a)."""
    from hil.experiments.bode import run_bode

    _print_summary(run_bode(out, quick=quick), "bode", out)


@experiment.command("holding")
def holding_cmd(
    out: Path = typer.Option(Path("out/holding")),
    quick: bool = typer.Option(False, help="the Le Tien gain sweep over 4 gains, not 7"),
) -> None:
    """1 Hz tracking while a hand holds the link and lets go (paper Fig. 4b–c)."""
    from hil.experiments.holding import run_holding

    _print_summary(run_holding(out, quick=quick), "holding", out)


@experiment.command("delay-placement")
def delay_placement_cmd(
    out: Path = typer.Option(Path("out/delay_placement")),
    quick: bool = typer.Option(False, help="shorter runs and fewer bisection steps"),
    workers: int = typer.Option(2, min=1, help="cells run at once (spawned processes)"),
    scheduler: str | None = typer.Option(
        None, help="a Dask scheduler's address (tcp://host:8786): run the cells there"
    ),
    delay: list[float] = typer.Option([], help="one-way delay(s), ms (default: the sweep's)"),
) -> None:
    """The whole robot against the PC link's delay × torque-loop placement (on-board, PC):
    stance, 1 Hz rotation, push recovery, the joint's 1 Hz lag; writes OUT/results.csv,
    results.md, summary.json and plots. Cells are cached (OUT/cache): a rerun resumes."""
    from dataclasses import replace

    from hil.experiments.cells import SchedulerError
    from hil.experiments.delay_placement import QUICK, Settings, run_delay_placement

    st = QUICK if quick else Settings()
    if delay:
        st = replace(st, delays_ms=tuple(delay))
    try:
        s = run_delay_placement(out, quick, workers=workers, scheduler=scheduler, settings=st)
    except SchedulerError as e:
        _fail(e)
        return
    console.print((out / "results.md").read_text(), markup=False)
    c = s["cells"]
    console.print(f"{c['total']} cells ({c['cached']} cached, {c['ran']} run); wrote {out}")


@experiment.command("push")
def push_cmd(
    out: Path = typer.Option(Path("out/push")),
    quick: bool = typer.Option(False, help="fewer bisection steps and shorter runs"),
    workers: int = typer.Option(2, min=1, help="trials run at once (spawned processes)"),
    as_built: str | None = typer.Option(None, help=AS_BUILT_HELP),
) -> None:
    """Largest survivable impulse at the waist, front/back/side, by bisection (paper §V.B)."""
    from hil.experiments.push import run_push

    s = run_push(out, quick=quick, workers=workers, as_built=_as_built(as_built))
    t = Table(title="largest survived push impulse at the waist")
    for c in ("direction", "survived (N·s)", "fell (N·s)", "trials"):
        t.add_column(c)
    for d, (lo, hi) in s["bracket"].items():
        t.add_row(d, _fmt(lo), _fmt(hi), str(len(s["trials"][d])))
    console.print(t)
    for n in s["notes"]:
        console.print(f"note: {n}")
    console.print(f"push: wrote {out / 'summary.json'}")


@app.command()
def identify(
    out: Path = typer.Option(Path("out/identify")),
    robot: str = typer.Option("rig", help="rig (its one joint) or coman (all 23 joints)"),
    joint: list[str] = typer.Option([], help="only these joint(s) (default: all)"),
    quick: bool = typer.Option(False, help="4 s runs instead of 6 s"),
) -> None:
    """Identify eq. 1 (k_t, k_e, R_m, J_m, τ_co, τ_v) of every joint by least squares (paper
    §II.A), each joint's as-built actuator on the rig; writes OUT/identification.json (true /
    fitted / relative error), OUT/identified.yaml (for a scenario's `boards: {model: FILE}`)
    and OUT/identification.md."""
    from hil.experiments.identify import PARAMS, run_identify

    try:
        r = run_identify(out, robot, quick=quick, joints=tuple(joint))
    except ValueError as e:
        _fail(HilError(str(e)))
        return
    t = Table(title=f"identification of {robot}: relative error, %")
    for c in ("joint", *PARAMS):
        t.add_column(c)
    for j, row in r["joints"].items():
        t.add_row(j, *(f"{100 * row[k]['rel_error']:.2f}" for k in PARAMS))
    console.print(t)
    console.print(f"largest: {100 * r['max_rel_error']:.2f} %; wrote {out}")


@app.command()
def report(
    out: Path = typer.Option(Path("out/report"), help="output folder"),
    quick: bool = typer.Option(
        False, help="the experiments' quick settings, 5 s scenarios, one joint per limb identified"
    ),
    workers: int | None = typer.Option(None, min=1, help="runs at once (default: every core)"),
) -> None:
    """The paper reproduced: Fig. 4a-f, Fig. 5, Fig. 6's scenarios, the identification and the
    timings, each with the paper's claim, what the emulator measured and whether they agree;
    writes OUT/report.md, report.html, report.json and the figures (runs cached in OUT/cache:
    a rerun resumes). Exit status 0 whether or not the paper's claims hold (the report says)."""
    from dataclasses import replace

    from hil.experiments.report import QUICK, ReportSettings, run_report

    st = replace(QUICK if quick else ReportSettings(), workers=workers)
    r = run_report(out, quick, settings=st)
    t = Table(title="the paper on the emulator")
    for c in ("figure", "agree", "measured"):
        t.add_column(c)
    for sec in r["sections"]:
        t.add_row(sec["title"], "yes" if sec["agree"] else "no", sec["measured"])
    console.print(t)
    console.print(f"report: wrote {out / 'report.md'} and {out / 'report.html'}")


@app.command()
def bench(
    out: Path = typer.Option(Path("out/bench")),
    repeats: int = typer.Option(5, min=1, help="repeated runs per figure (medians)"),
) -> None:
    """Real-time factors and per-node costs (single joint, whole body), CAN frames/s, Zenoh
    round trips, the whole-body controller step, against their targets; writes
    OUT/bench.json."""
    from hil.bench import body_tables, run_bench, tables

    summary = run_bench(out, repeats=repeats)
    for t in [*tables(summary), *body_tables(summary)]:
        console.print(t)
    m = summary["machine"]
    console.print(
        f"traces identical across runs and runtimes: {summary['traces_identical']} "
        f"(whole body: {summary['whole_body']['traces_identical']}); load average "
        f"{m['load_avg_1min_before']:.2f} → {m['load_avg_1min_after']:.2f} on {m['cpus']} "
        f"CPUs ({m['cpu']})"
    )
    tg = summary["targets"]
    missed = [k for k, x in tg.items() if not x["met"]]
    console.print(
        f"targets met: {len(tg) - len(missed)}/{len(tg)}"
        + (f" (not met: {', '.join(missed)})" if missed else "")
    )
    console.print(f"bench: wrote {out / 'bench.json'}")


@app.command()
def profile(
    out: Path = typer.Option(Path("out/profile"), help="output folder"),
    single_joint_ticks: int = typer.Option(2000, min=1, help="measured single-joint ticks"),
    whole_body_ticks: int = typer.Option(200, min=1, help="measured whole-body ticks"),
    telemetry: bool = typer.Option(
        False, help="also the whole body over 1000 ticks without and with --rerun save"
    ),
) -> None:
    """Callgrind instructions per tick, in total and per node, of the single joint and the
    whole body in the in-process runtime; writes OUT/profile.json (see hil/profile.py)."""
    from hil.profile import CASES, TELEMETRY_CASES, ProfileError, profile_table, run_profile

    ticks = {"single_joint": single_joint_ticks, "whole_body": whole_body_ticks}
    cases = {name: (cfg, warmup, ticks[name]) for name, (cfg, warmup, _) in CASES.items()}
    if telemetry:
        cases.update(TELEMETRY_CASES)
    try:
        summary = run_profile(out, cases)
    except ProfileError as e:
        _fail(e)
    console.print(profile_table(summary))
    console.print(f"profile: wrote {out / 'profile.json'}")


def _print_summary(summary: dict[str, Any], name: str, out: Path) -> None:
    console.print_json(json.dumps(summary, default=float))
    console.print(f"{name}: wrote {out}")


if __name__ == "__main__":
    app()
