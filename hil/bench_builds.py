"""Pure against compiled build, side by side: the in-process real-time factors of both.

:func:`compare_builds` runs each measurement in a fresh child process per build — the pure
sources, and the compiled tree of :mod:`hil.compiled` when one is built and fresh —
alternating the builds run by run, so both see the same machine load. Every child runs
``python -m hil.bench_builds KIND CONFIG SIM_S`` and prints one JSON line: its build (which
modules it imported compiled), the run's ``rtf`` and ``trace_sha256``. The two builds must
give the same trace: ``traces_identical`` says whether they did.

``KIND`` is ``single_joint`` (:func:`hil.runtime.inprocess.run_inprocess`, memory CAN) or
``whole_body`` (:func:`hil.runtime.inprocess.run_inprocess`).

:func:`compare_controller` does the same for the whole-body controller step, isolated
(:func:`hil.bench_controller.controller_timings`, kind ``controller``: the third argument is
then the number of steps timed), figure by figure the median over the repeats.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any

from rich.table import Table

from hil.compiled import DEFAULT_OUT, MANIFEST, check_fresh, compiler_status, env_for

KINDS = ("single_joint", "whole_body")
CONTROLLER = "controller"


def _child(kind: str, config: Path, sim_s: float) -> dict[str, Any]:
    """Run one in-process measurement here (the child's side)."""
    from hil.compiled import status

    if kind == CONTROLLER:
        from hil.bench_controller import controller_timings
        from hil.config import load_scenario

        body = load_scenario(config)
        timings = controller_timings(round(sim_s), body.mjcf, body.rates.control_hz)
        return {"timings": timings, **status().as_dict()}
    if kind == "single_joint":
        from hil.config import load_scenario
        from hil.runtime.inprocess import run_inprocess

        r = run_inprocess(load_scenario(config, duration_s=sim_s))
    else:
        from hil.config import load_scenario
        from hil.runtime.inprocess import run_inprocess

        scenario = load_scenario(config).model_copy(update={"duration_s": sim_s})
        r = run_inprocess(scenario)
    return {"rtf": r.rtf, "trace_sha256": r.trace.sha256, **status().as_dict()}


def _run_child(kind: str, config: Path, sim_s: float, tree: Path | None) -> dict[str, Any]:
    cmd = [sys.executable, "-m", "hil.bench_builds", kind, str(config.resolve()), repr(sim_s)]
    proc = subprocess.run(cmd, env=env_for(tree), capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"bench child {cmd} failed:\n{proc.stderr[-3000:]}")
    return dict(json.loads(proc.stdout.strip().splitlines()[-1]))


def compiled_tree(tree: Path = DEFAULT_OUT) -> tuple[Path | None, str]:
    """The compiled tree to measure, or None and why not."""
    if not (tree / MANIFEST).exists():
        ok, why = compiler_status()
        hint = "build it with `make fast`" if ok else f"this machine cannot build it: {why}"
        return None, f"no compiled tree at {tree} ({hint})"
    try:
        check_fresh(tree)
    except Exception as e:  # StaleCompiledBuildError: say so, measure the pure build only
        return None, str(e)
    return tree, "ok"


def compare_builds(
    measurements: dict[str, tuple[Path, float]], repeats: int, tree: Path = DEFAULT_OUT
) -> dict[str, Any]:
    """``{kind: {"pure": spread, "compiled": spread, "ratio": …, "traces_identical": …}}`` for
    each ``kind → (config, sim_s)`` of ``measurements`` (see the module doc)."""
    use, why = compiled_tree(tree)
    builds: dict[str, Path | None] = {"pure": None}
    if use is not None:
        builds["compiled"] = use
    out: dict[str, Any] = {"compiled_tree": str(use) if use else None, "compiled_status": why}
    for kind, (config, sim_s) in measurements.items():
        runs: dict[str, list[dict[str, Any]]] = {b: [] for b in builds}
        for _ in range(repeats):
            for b, t in builds.items():
                runs[b].append(_run_child(kind, config, sim_s, t))
        fig: dict[str, Any] = {"config": str(config), "sim_s": sim_s}
        for b, rs in runs.items():
            rtf = [r["rtf"] for r in rs]
            fig[b] = {
                "median": statistics.median(rtf), "min": min(rtf), "max": max(rtf), "runs": rtf,
                "compiled_modules": len(rs[0]["compiled_modules"]),
            }  # fmt: skip
        if "compiled" in fig:
            fig["ratio_compiled_to_pure"] = fig["compiled"]["median"] / fig["pure"]["median"]
        hashes = {r["trace_sha256"] for rs in runs.values() for r in rs}
        fig["traces_identical"] = len(hashes) == 1
        out[kind] = fig
    return out


def compare_controller(
    config: Path, n: int, repeats: int, tree: Path = DEFAULT_OUT
) -> dict[str, Any]:
    """The isolated controller step of each build (see the module doc): ``{"pure": timings,
    "compiled": timings, "compiled_status": …}``, each timing the median of the repeats'
    medians (and p99s)."""
    use, why = compiled_tree(tree)
    builds: dict[str, Path | None] = {"pure": None}
    if use is not None:
        builds["compiled"] = use
    runs: dict[str, list[dict[str, Any]]] = {b: [] for b in builds}
    for _ in range(repeats):
        for b, t in builds.items():
            runs[b].append(_run_child(CONTROLLER, config, float(n), t))
    out: dict[str, Any] = {"config": str(config), "n": n, "compiled_status": why}
    for b, rs in runs.items():
        first = rs[0]["timings"]
        merged: dict[str, Any] = {}
        for key, value in first.items():
            if isinstance(value, dict):
                merged[key] = {
                    stat: statistics.median(r["timings"][key][stat] for r in rs) for stat in value
                }
            else:
                merged[key] = value
        merged["compiled_modules"] = len(rs[0]["compiled_modules"])
        merged["repeats"] = len(rs)
        out[b] = merged
    return out


def builds_table(builds: dict[str, Any], targets: dict[str, float]) -> Table:
    """:func:`compare_builds`'s figures as a rich table (``targets``: min RTF by kind)."""
    t = Table(title="in-process RTF by build, side by side (child processes, alternating)")
    for col in ("runtime", "build", "median", "min", "max", "compiled modules", "target"):
        t.add_column(col, justify="left" if col in ("runtime", "build") else "right")
    for kind in KINDS:
        fig = builds.get(kind)
        if fig is None:
            continue
        for b in ("pure", "compiled"):
            if b in fig:
                r = fig[b]
                t.add_row(kind, b, f"{r['median']:.3g}", f"{r['min']:.3g}", f"{r['max']:.3g}",
                          str(r["compiled_modules"]), f"≥ {targets[kind]:g}")  # fmt: skip
    ratios = [
        f"{k}: compiled/pure {builds[k]['ratio_compiled_to_pure']:.2f}, traces identical "
        f"{builds[k]['traces_identical']}"
        for k in KINDS
        if k in builds and "ratio_compiled_to_pure" in builds[k]
    ]
    t.caption = "; ".join(ratios) if ratios else f"compiled build: {builds['compiled_status']}"
    return t


def best_build(fig: dict[str, Any]) -> tuple[str, float]:
    """The build with the higher median RTF in one :func:`compare_builds` entry."""
    names = [b for b in ("pure", "compiled") if b in fig]
    best = max(names, key=lambda b: fig[b]["median"])
    return best, float(fig[best]["median"])


if __name__ == "__main__":
    kind, config, sim_s = sys.argv[1], Path(sys.argv[2]), float(sys.argv[3])
    if kind not in (*KINDS, CONTROLLER):
        raise SystemExit(f"kind must be one of {(*KINDS, CONTROLLER)}, got {kind!r}")
    print(json.dumps(_child(kind, config, sim_s)))
