"""Experiment cells: independent runs, cached by the hash of their configuration, run in
parallel on local processes or on a Dask cluster, with a progress bar.

A cell is a JSON-ready mapping (what to run: the scenario as JSON and the measurement's
settings) and a module-level function that runs it and returns a JSON-ready record. Its
key is the SHA-256 of the function's name and the cell's canonical JSON: the same cell
gives the same key in every process and on every machine, and a changed scenario or
setting gives another. Results are written to ``CACHE/<key>.json`` as each cell finishes,
so an interrupted sweep resumes where it stopped; a record is only cached when it ran (an
exception is kept in the record, ``error``, and not cached, so it is retried).

Execution: ``scheduler`` None runs cells on ``workers`` spawned processes (never fork:
MuJoCo and Zenoh state); an address (``tcp://host:8786``) submits them to that Dask
``distributed`` scheduler (the optional extra ``humanoid-hil[cluster]``), whose workers must
have the project installed.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from bus.errors import HilError

CellFn = Callable[[dict[str, Any]], dict[str, Any]]


class SchedulerError(HilError):
    """The Dask scheduler named cannot be used (not installed, or not answering)."""


def cell_key(fn: CellFn, cell: dict[str, Any]) -> str:
    """The cell's cache key: SHA-256 of the function's qualified name and the cell's JSON."""
    text = json.dumps(
        {"fn": f"{fn.__module__}.{fn.__qualname__}", "cell": cell},
        sort_keys=True,
        separators=(",", ":"),
    )
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass
class CellRun:
    """What :func:`run_cells` did: the records in the cells' order and how many came from
    the cache."""

    records: list[dict[str, Any]]
    cached: int
    ran: int


def _run_one(fn: CellFn, cell: dict[str, Any]) -> dict[str, Any]:
    t0 = time.perf_counter()
    try:
        rec = fn(cell)
    except Exception as e:  # a cell that breaks is reported in its row, the sweep goes on
        rec = {"error": f"{type(e).__name__}: {e}"}
    return {**rec, "wall_s": time.perf_counter() - t0}


def run_cells(
    fn: CellFn,
    cells: Sequence[dict[str, Any]],
    cache_dir: Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    label: str = "cells",
    progress: bool = True,
) -> CellRun:
    """Every cell's record (cached ones read, the others run and cached)."""
    cache_dir.mkdir(parents=True, exist_ok=True)
    keys = [cell_key(fn, c) for c in cells]
    records: list[dict[str, Any] | None] = [None] * len(cells)
    todo = []
    for i, k in enumerate(keys):
        f = cache_dir / f"{k}.json"
        if f.is_file():
            records[i] = json.loads(f.read_text())
        else:
            todo.append(i)
    cached = len(cells) - len(todo)

    def done(i: int, rec: dict[str, Any]) -> None:
        records[i] = rec
        if "error" not in rec:
            tmp = cache_dir / f"{keys[i]}.json.part"
            tmp.write_text(json.dumps(rec, sort_keys=True, default=float))
            tmp.replace(cache_dir / f"{keys[i]}.json")

    with Progress(
        TextColumn(f"[bold]{label}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("{task.description}"),
        disable=not progress,
        transient=False,
    ) as bar:
        task = bar.add_task(f"{cached} cached", total=len(cells), completed=cached)
        if scheduler is not None:
            _on_dask(fn, cells, todo, scheduler, done, lambda: bar.advance(task))
        else:
            n = workers or min(len(todo), os.cpu_count() or 1)
            if n <= 1 or len(todo) <= 1:
                for i in todo:
                    done(i, _run_one(fn, cells[i]))
                    bar.advance(task)
            else:
                ctx = mp.get_context("spawn")
                with ProcessPoolExecutor(max_workers=n, mp_context=ctx) as pool:
                    futures: dict[Future[dict[str, Any]], int] = {
                        pool.submit(_run_one, fn, cells[i]): i for i in todo
                    }
                    for fut in as_completed(futures):
                        done(futures[fut], fut.result())
                        bar.advance(task)
    assert all(r is not None for r in records)
    return CellRun([r for r in records if r is not None], cached, len(todo))


def _on_dask(
    fn: CellFn,
    cells: Sequence[dict[str, Any]],
    todo: list[int],
    address: str,
    done: Callable[[int, dict[str, Any]], None],
    advance: Callable[[], None],
) -> None:
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError as e:
        raise SchedulerError(
            "--scheduler needs Dask's distributed scheduler: pip install 'humanoid-hil[cluster]'"
        ) from e
    try:
        client = Client(address, timeout=10)
    except OSError as e:
        raise SchedulerError(f"no Dask scheduler answers at {address}: {e}") from e
    try:
        futures = {client.submit(_run_one, fn, cells[i], pure=False): i for i in todo}
        for fut in dask_completed(futures):
            done(futures[fut], fut.result())
            advance()
    finally:
        client.close()
