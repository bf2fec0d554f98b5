"""``hil experiment push``: the largest impulse at the waist the standing robot survives,
pushed to the front (+x), the back (−x) and the side (+y) (paper §V.B, push recovery).

Every trial is ``configs/scenarios/stance.yaml`` with one push added
(:class:`plant.config.PushConfig`): ``impulse / push_duration_s`` newtons along the
direction at the origin of the ``Waist`` body for ``push_duration_s`` from ``push_at_s``, and
the run lasts ``after_s`` beyond the push's end. "Survived" = not fallen
(:func:`hil.body_metrics.fall`: base below ``fell_base_height_m`` or a body other than the
feet on the floor, at any tick of the run); a run that raises counts as not survived and
keeps its error.

Search, per direction: from ``first_n_s`` the impulse doubles while the robot survives (up
to ``max_n_s``), then bisects the bracket [largest survived, smallest fallen] until
``steps`` trials or a bracket narrower than ``tolerance_n_s``. Every impulse tried is inside
the current bracket, so the survived trials all lie below the fallen ones. One unpushed
trial (impulse 0) checks the lower end (``baseline``). Directions run interleaved on ``workers``
spawned processes (each direction's next impulse depends on its previous trial only).

``summary.json``: ``{"front": N·s, "back": N·s, "side": N·s}`` — the largest survived impulse
(0.0 when only the unpushed run survived, None when even that fell) — plus ``bracket``
(``[survived, fell]``, fell None if no trial fell up to ``max_n_s``), ``trials`` per
direction in the order run, ``baseline`` and ``settings``.
"""

from __future__ import annotations

import multiprocessing as mp
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil.experiments.common import write_json
from hil.runtime.result import json_safe

if TYPE_CHECKING:
    from hil.config import Scenario

SCENARIO = Path(__file__).resolve().parents[2] / "configs" / "scenarios" / "stance.yaml"
DIRECTIONS: dict[str, tuple[float, float, float]] = {
    "front": (1.0, 0.0, 0.0),
    "back": (-1.0, 0.0, 0.0),
    "side": (0.0, 1.0, 0.0),
}


@dataclass(frozen=True)
class PushSettings:
    push_at_s: float = 1.0
    push_duration_s: float = 0.1
    after_s: float = 3.0
    first_n_s: float = 8.0
    max_n_s: float = 64.0
    steps: int = 6
    tolerance_n_s: float = 0.25
    body: str = "Waist"
    scenario: str = str(SCENARIO)
    directions: tuple[str, ...] = tuple(DIRECTIONS)
    workers: int = 2
    baseline: bool = True  # False: the unpushed run is not tried (its survival assumed)
    as_built: int | str | None = None  # the robot as built: a seed, "off" (None: the file's)
    scenario_json: str | None = None  # the scenario itself (then ``scenario`` is not read)

    @property
    def duration_s(self) -> float:
        return self.push_at_s + self.push_duration_s + self.after_s


QUICK = PushSettings(push_at_s=0.3, after_s=1.5, steps=3)


def pushed(sc: Scenario, s: PushSettings, direction: str, impulse: float) -> Scenario:
    """``sc`` lasting ``s.duration_s`` with one push of ``impulse`` N·s along ``direction``
    (a key of :data:`DIRECTIONS`) on ``s.body`` at ``s.push_at_s`` (none for impulse 0)."""
    from plant.config import PushConfig

    pushes: tuple[PushConfig, ...] = ()
    if impulse > 0:
        push = PushConfig(
            at_s=s.push_at_s,
            duration_s=s.push_duration_s,
            force_n=impulse / s.push_duration_s,
            direction=DIRECTIONS[direction],
            body=s.body,
        )
        pushes = (push,)
    return sc.model_copy(
        update={
            "duration_s": s.duration_s,
            "name": f"push_{direction}_{impulse:g}",
            "plant": sc.plant.model_copy(update={"pushes": pushes}),
        }
    )


def trial(job: tuple[PushSettings, str, float]) -> dict[str, Any]:
    """One run: ``impulse`` N·s along ``direction`` (a key of :data:`DIRECTIONS`; any for
    impulse 0); the trial's record (in a spawned process)."""
    from hil.body_metrics import body_metrics
    from hil.config import Scenario, load_scenario
    from hil.runtime.inprocess import run_inprocess

    s, direction, impulse = job
    rec: dict[str, Any] = {"impulse_n_s": impulse, "force_n": impulse / s.push_duration_s}
    t0 = time.perf_counter()
    try:
        if s.scenario_json is not None:
            sc = Scenario.model_validate_json(s.scenario_json)
        else:
            sc = load_scenario(
                s.scenario, **({} if s.as_built is None else {"as_built": s.as_built})
            )
        sc = pushed(sc, s, direction, impulse)
        result = run_inprocess(sc)
        m = body_metrics(result, sc)
        rec.update(
            survived=not m["fell"],
            fell_at_s=m["fell_at_s"],
            com_rms_error_m=m["com_rms_error_m"],
            max_foot_slip_m=m["max_foot_slip_m"],
            trace_sha256=m["trace_sha256"],
        )
    except Exception as e:  # a run that breaks did not survive; say why
        rec.update(survived=False, fell_at_s=None, error=f"{type(e).__name__}: {e}")
    rec["wall_s"] = time.perf_counter() - t0
    return rec


@dataclass
class Search:
    """Doubling then bisection of one direction's impulse (see the module doc)."""

    s: PushSettings
    survived: float = 0.0
    fell: float | None = None
    trials: list[dict[str, Any]] = field(default_factory=list)
    _next: float | None = None

    def __post_init__(self) -> None:
        self._next = min(self.s.first_n_s, self.s.max_n_s)

    def propose(self) -> float | None:
        if len(self.trials) >= self.s.steps or self._next is None:
            return None
        if self.fell is not None and self.fell - self.survived <= self.s.tolerance_n_s:
            return None
        return self._next

    def record(self, rec: dict[str, Any]) -> None:
        self.trials.append(rec)
        x = float(rec["impulse_n_s"])
        if rec["survived"]:
            self.survived = max(self.survived, x)
        else:
            self.fell = x if self.fell is None else min(self.fell, x)
        if self.fell is not None:
            self._next = 0.5 * (self.survived + self.fell)
        elif x >= self.s.max_n_s:
            self._next = None  # survived the largest impulse allowed
        else:
            self._next = min(2.0 * x, self.s.max_n_s)


def _search(
    s: PushSettings, submit: Callable[[tuple[PushSettings, str, float]], Future[dict[str, Any]]]
) -> tuple[dict[str, Search], dict[str, Any]]:
    searches = {d: Search(s) for d in s.directions}
    pending: dict[Future[dict[str, Any]], str | None] = {}
    if s.baseline:
        pending[submit((s, "none", 0.0))] = None
    for d, search in searches.items():
        x = search.propose()
        if x is not None:
            pending[submit((s, d, x))] = d
    baseline: dict[str, Any] = {}
    while pending:
        done, _ = wait(pending, return_when=FIRST_COMPLETED)
        for fut in done:
            which = pending.pop(fut)
            rec = fut.result()
            if which is None:
                baseline = rec
                continue
            searches[which].record(rec)
            x = searches[which].propose()
            if x is not None:
                pending[submit((s, which, x))] = which
    return searches, baseline


class _Inline:
    """A one-process stand-in for the pool (``workers=1``)."""

    def submit(self, job: tuple[PushSettings, str, float]) -> Future[dict[str, Any]]:
        f: Future[dict[str, Any]] = Future()
        f.set_result(trial(job))
        return f


def run_push(out: Path, quick: bool = False, **changes: Any) -> dict[str, Any]:
    """Run the search (``quick``: :data:`QUICK` settings; ``changes``: fields of
    :class:`PushSettings` to override); write and return ``out/summary.json``."""
    s = replace(QUICK if quick else PushSettings(), **changes)
    unknown = set(s.directions) - set(DIRECTIONS)
    if unknown:
        raise ValueError(f"unknown push direction(s) {sorted(unknown)}; known: {list(DIRECTIONS)}")
    t0 = time.perf_counter()
    if s.workers <= 1:
        searches, baseline = _search(s, _Inline().submit)
    else:
        ctx = mp.get_context("spawn")  # never fork: MuJoCo / Zenoh state
        with ProcessPoolExecutor(max_workers=s.workers, mp_context=ctx) as pool:
            searches, baseline = _search(s, lambda job: pool.submit(trial, job))
    base_ok = bool(baseline.get("survived")) or not s.baseline
    summary: dict[str, Any] = {}
    for d, search in searches.items():
        summary[d] = search.survived if base_ok or search.survived > 0 else None
    summary["bracket"] = {d: [summary[d], se.fell] for d, se in searches.items()}
    summary["trials"] = {d: se.trials for d, se in searches.items()}
    summary["baseline"] = baseline or None
    notes = []
    if not s.baseline:
        notes.append("the unpushed run was not tried: 0 N·s assumed survivable")
    elif not base_ok:
        notes.append("the unpushed run fell (or failed): the lower end is not established")
    for d, se in searches.items():
        if se.fell is None:
            notes.append(f"{d}: no trial fell up to {se.survived:g} N·s (the bracket is open)")
        if any("error" in t for t in se.trials):
            notes.append(f"{d}: some trials raised (counted as not survived; see their error)")
    summary["notes"] = notes
    summary["settings"] = {**asdict(s), "duration_s": s.duration_s}
    summary["wall_s"] = time.perf_counter() - t0
    summary = json_safe(summary)
    write_json(out / "summary.json", summary)
    return summary


__all__ = ["DIRECTIONS", "QUICK", "PushSettings", "Search", "run_push", "trial"]
