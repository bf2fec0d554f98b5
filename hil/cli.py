"""``hil``: the lab bench's command line."""

from __future__ import annotations

import json
from enum import Enum
from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.table import Table

from bus.errors import HilError

app = typer.Typer(add_completion=False, no_args_is_help=True, help=__doc__)
experiment = typer.Typer(no_args_is_help=True, help="The paper's experiments.")
app.add_typer(experiment, name="experiment")
console = Console()


class Runtime(str, Enum):
    inprocess = "inprocess"
    multiprocess = "multiprocess"


class InProcessCan(str, Enum):
    memory = "memory"
    virtual = "virtual"


class Rerun(str, Enum):
    none = "none"
    save = "save"
    spawn = "spawn"
    serve = "serve"


def _fail(e: HilError) -> None:
    console.print(f"[bold red]error:[/] {e}")
    raise typer.Exit(2)


def summary_table(title: str, rows: dict[str, Any]) -> Table:
    t = Table(title=title, show_header=False)
    for k, v in rows.items():
        t.add_row(k, f"{v:.6g}" if isinstance(v, float) else str(v))
    return t


@app.command()
def run(
    config: Path = typer.Argument(..., help="scenario YAML, e.g. configs/single_joint.yaml"),
    runtime: Runtime = typer.Option(Runtime.inprocess, help="lockstep runtime"),
    duration: float | None = typer.Option(None, help="simulated seconds (default: the file's)"),
    seed: int | None = typer.Option(None, help="run seed (default: the file's)"),
    out: Path = typer.Option(Path("out/run"), help="output folder"),
    rerun: Rerun = typer.Option(Rerun.none, help="telemetry: none, save (.rrd), spawn, serve"),
    can: InProcessCan = typer.Option(
        InProcessCan.memory, help="in-process CAN bus: memory, or python-can's virtual"
    ),
) -> None:
    """Run a scenario; writes OUT/metrics.json (and OUT/recording.rrd with --rerun save)."""
    from hil.config import load_scenario
    from hil.runtime import run_scenario

    try:
        scenario = load_scenario(config, **_overrides(duration, seed))
        result = run_scenario(
            scenario,
            runtime=runtime.value,
            out_dir=out,
            rerun=rerun.value,
            can_interface=can.value,
        )
    except HilError as e:
        _fail(e)
        return
    m = result.write(out)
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
    console.print(summary_table(f"hil run {config}", rows))
    console.print(
        f"wrote {out / 'metrics.json'}"
        + (f" and {out / 'recording.rrd'}" if rerun == Rerun.save else "")
    )


@app.command()
def node(
    role: str = typer.Argument(..., help="plant, boards/<bus> or pc"),
    config: Path = typer.Option(..., help="scenario YAML (the same file for every node)"),
    connect: list[str] = typer.Option([], help="Zenoh endpoint(s) to connect to"),
    listen: list[str] = typer.Option([], help="Zenoh endpoint(s) to listen on"),
    duration: float | None = typer.Option(None, help="simulated seconds (same for all nodes)"),
    seed: int | None = typer.Option(None, help="run seed (same for all nodes)"),
) -> None:
    """Run one node of the multi-process lockstep (one container each in docker compose)."""
    from bus.clock import TickClock
    from hil.config import load_scenario
    from hil.runtime.node_main import run_node

    try:
        s = load_scenario(config, **_overrides(duration, seed))
        ticks = TickClock(s.rates.control_hz).ticks_for(s.duration_s)
        code = run_node(role, s, ticks, listen=tuple(listen), connect=tuple(connect))
    except HilError as e:
        _fail(e)
        return
    raise typer.Exit(code)


@app.command()
def supervise(
    config: Path = typer.Argument(..., help="scenario YAML (the nodes' file)"),
    connect: list[str] = typer.Option([], help="Zenoh endpoint(s), e.g. the router"),
    listen: list[str] = typer.Option([], help="Zenoh endpoint(s) to listen on"),
    duration: float | None = typer.Option(None),
    seed: int | None = typer.Option(None),
    out: Path = typer.Option(Path("out/run")),
    rerun: Rerun = typer.Option(Rerun.none),
) -> None:
    """Supervise nodes started with ``hil node``: release tick 0, hash, write metrics.json."""
    from hil.config import load_scenario
    from hil.runtime.multiprocess import supervise_external

    try:
        s = load_scenario(config, **_overrides(duration, seed))
        r = supervise_external(
            s, listen=tuple(listen), connect=tuple(connect), out_dir=out, rerun=rerun.value
        )
    except HilError as e:
        _fail(e)
        return
    m = r.write(out)
    console.print(
        summary_table(
            f"hil supervise {config}", {k: m[k] for k in ("sim_time_s", "rtf", "trace_sha256")}
        )
    )


def _overrides(duration: float | None, seed: int | None) -> dict[str, Any]:
    o: dict[str, Any] = {}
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
def holding_cmd(out: Path = typer.Option(Path("out/holding"))) -> None:
    """1 Hz tracking while a hand holds the link and lets go (paper Fig. 4b–c)."""
    from hil.experiments.holding import run_holding

    _print_summary(run_holding(out), "holding", out)


@app.command()
def identify(out: Path = typer.Option(Path("out/identify"))) -> None:
    """Identify eq. 1 (k_t, R_m, J_m, τ_co, τ_v) by least squares (paper §II.A)."""
    from hil.experiments.identify import run_identify

    _print_summary(run_identify(out), "identification", out)


@app.command()
def bench(
    out: Path = typer.Option(Path("out/bench")),
    repeats: int = typer.Option(5, help="repeated runs per figure (medians)"),
) -> None:
    """Real-time factors, per-node costs, CAN frames/s and Zenoh round trips; writes
    OUT/bench.json."""
    from hil.bench import run_bench, tables

    summary = run_bench(out, repeats=repeats)
    for t in tables(summary):
        console.print(t)
    m = summary["machine"]
    console.print(
        f"traces identical across runs and runtimes: {summary['traces_identical']}; "
        f"load average {m['load_avg_1min_before']:.2f} → {m['load_avg_1min_after']:.2f} "
        f"on {m['cpus']} CPUs"
    )
    console.print(f"bench: wrote {out / 'bench.json'}")


def _print_summary(summary: dict[str, Any], name: str, out: Path) -> None:
    console.print_json(json.dumps(summary, default=float))
    console.print(f"{name}: wrote {out}")


if __name__ == "__main__":
    app()
