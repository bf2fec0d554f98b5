"""Discrete events as Rerun text-log entries, found where trace signals change.

* ``log/boards/<joint>``: a board's state (and mode while enabled) on every change, and each
  fault bit raised (WARN; ERROR for an E-STOP) or cleared;
* ``log/wbc``: a QP failure (the failure count steps up) and the first solve after one;
* ``log/estimator/<name>``: an estimator's solver failure;
* ``log/plant``: a foot touching down or lifting off, a push starting or ending.

Every row of a chunk is read (an event between two plotted samples is still logged).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr

from bus.messages import BoardState, Fault, Mode
from hil.telemetry.config import TIMELINE


@dataclass(frozen=True)
class Watch:
    """A signal to watch, the entity its events go to, and what a change says:
    ``describe(old, new)`` → ``[(text, level), ...]`` (``old`` NaN before the first row)."""

    signal: str
    entity: str
    describe: Callable[[float, float], list[tuple[str, str]]]


def _state_name(state: float, mode: float) -> str:
    try:
        s = BoardState(int(state)).name
    except ValueError:
        return f"state {state:g}"
    if s == "ENABLED":
        try:
            return f"ENABLED/{Mode(int(mode)).name}"
        except ValueError:
            return s
    return s


def _faults(bits: int) -> str:
    return "|".join(f.name or "" for f in Fault if f and bits & int(f)) or "none"


def fault_change(joint: str) -> Callable[[float, float], list[tuple[str, str]]]:
    def describe(old: float, new: float) -> list[tuple[str, str]]:
        o = 0 if np.isnan(old) else int(old)
        n = int(new)
        out = []
        raised, cleared = n & ~o, o & ~n
        if raised:
            level = "ERROR" if raised & int(Fault.ESTOP) else "WARN"
            out.append((f"{joint}: fault {_faults(raised)} raised (now {_faults(n)})", level))
        if cleared:
            out.append((f"{joint}: fault {_faults(cleared)} cleared", "INFO"))
        return out

    return describe


def count_step(what: str, level: str = "WARN") -> Callable[[float, float], list[tuple[str, str]]]:
    def describe(old: float, new: float) -> list[tuple[str, str]]:
        if np.isnan(old) or new <= old:
            return []
        return [(f"{what} (total {int(new)})", level)]

    return describe


def edge(on: str, off: str) -> Callable[[float, float], list[tuple[str, str]]]:
    def describe(old: float, new: float) -> list[tuple[str, str]]:
        if np.isnan(old):
            return [(on, "INFO")] if new > 0.5 else []
        return [(on if new > 0.5 else off, "INFO")]

    return describe


class EventLog:
    """The events of the module doc for the signals a trace has (``names``)."""

    def __init__(self, names: set[str], joints: Sequence[str], feet: Sequence[str]) -> None:
        self.watches: list[Watch] = []
        self.boards = [j for j in joints if f"board/{j}/state" in names]
        for j in joints:
            if f"board/{j}/faults" in names:
                self.watches.append(Watch(f"board/{j}/faults", f"log/boards/{j}", fault_change(j)))
        if "pc/wbc/qp_failures" in names:
            self.watches.append(Watch("pc/wbc/qp_failures", "log/wbc", count_step("QP failed")))
        if "pc/wbc/ok" in names:
            self.watches.append(Watch("pc/wbc/ok", "log/wbc", _solved_again))
        for e in ("staged", "kinematic"):
            s = f"pc/est/{e}/solver_failures"
            if s in names:
                self.watches.append(
                    Watch(s, f"log/estimator/{e}", count_step(f"{e}: solve failed"))
                )
        for f in feet:
            if f"plant/contact/{f}" in names:
                self.watches.append(Watch(f"plant/contact/{f}", "log/plant",
                                          edge(f"{f} touches down", f"{f} lifts off")))  # fmt: skip
        if "plant/push_active" in names:
            self.watches.append(
                Watch("plant/push_active", "log/plant", edge("push starts", "push ends"))
            )
        self._last: dict[str, float] = {}
        self._labels: dict[str, str] = {}  # each board's last state label
        self._codes: dict[str, float] = {}  # and its last 16 · state + mode

    @property
    def signals(self) -> tuple[str, ...]:
        states = [f"board/{j}/{k}" for j in self.boards for k in ("state", "mode")]
        return tuple(dict.fromkeys([*states, *(w.signal for w in self.watches)]))

    def log(self, rec: rr.RecordingStream, t_s: np.ndarray, values: dict[str, np.ndarray]) -> None:
        """Every change in the rows ``values`` (each of :attr:`signals`, at times ``t_s``)."""
        by_entity: dict[str, list[tuple[float, str, str]]] = {}
        if self.boards:  # 16 · state + mode of every board, all rows at once
            codes = np.stack(
                [values[f"board/{j}/state"] * 16.0 + values[f"board/{j}/mode"] for j in self.boards]
            )
            last = np.array([self._codes.get(j, np.nan) for j in self.boards])
            for b, i in zip(*np.nonzero(_changed(codes, last)), strict=True):
                j = self.boards[b]
                st, md = divmod(float(codes[b, i]), 16.0)
                label = _state_name(st, md)
                old = self._labels.get(j)
                if label == old:
                    continue  # the mode changed outside ENABLED: the same label
                text = f"{j}: {label}" if old is None else f"{j}: {old} → {label}"
                level = "WARN" if label in ("FAULT", "ESTOP") else "INFO"
                by_entity.setdefault(f"log/boards/{j}", []).append((t_s[i], text, level))
                self._labels[j] = label
            self._codes.update(_last_finite(self.boards, codes, self._codes))
        if self.watches:
            vals = np.stack([values[w.signal] for w in self.watches])
            last = np.array([self._last.get(w.signal, np.nan) for w in self.watches])
            prev = np.concatenate([last[:, None], vals[:, :-1]], axis=1)
            for k, i in zip(*np.nonzero(_changed(vals, last)), strict=True):
                w = self.watches[k]
                for text, level in w.describe(float(prev[k, i]), float(vals[k, i])):
                    by_entity.setdefault(w.entity, []).append((t_s[i], text, level))
            self._last.update(_last_finite([w.signal for w in self.watches], vals, self._last))
        for entity, events in by_entity.items():
            events.sort(key=lambda e: e[0])
            rec.send_columns(
                entity,
                indexes=[rr.TimeColumn(TIMELINE, duration=np.array([e[0] for e in events]))],
                columns=[
                    rr.ComponentColumn(TEXT, _Strings(TEXT, [e[1] for e in events])),
                    rr.ComponentColumn(LEVEL, _Strings(LEVEL, [e[2] for e in events])),
                ],
            )


TEXT = rr.TextLog.descriptor_text()
LEVEL = rr.TextLog.descriptor_level()


class _Strings:
    """Strings as a component batch (``TextLog``'s text or level), without the archetype's
    per-call validation."""

    def __init__(self, descriptor: Any, texts: Sequence[str]) -> None:
        self.descriptor = descriptor
        self.array = pa.array(texts, pa.utf8())

    def component_descriptor(self) -> Any:
        return self.descriptor

    def as_arrow_array(self) -> pa.Array:
        return self.array


def _changed(rows: np.ndarray, last: np.ndarray) -> np.ndarray:
    """Where each row of ``rows`` (signals × ticks) takes a new finite value, ``last`` being
    each signal's value before the first tick (NaN: none)."""
    prev = np.concatenate([last[:, None], rows[:, :-1]], axis=1)
    return np.isfinite(rows) & (rows != prev)


def _last_finite(keys: Sequence[str], rows: np.ndarray, old: dict[str, float]) -> dict[str, float]:
    """Each key's last finite value in its row of ``rows``, else its ``old`` one."""
    out = {}
    for key, row in zip(keys, rows, strict=True):
        finite = row[np.isfinite(row)]
        if finite.size:
            out[key] = float(finite[-1])
        elif key in old:
            out[key] = old[key]
    return out


def _solved_again(old: float, new: float) -> list[tuple[str, str]]:
    if not np.isnan(old) and old < 0.5 <= new:
        return [("WBC: solving again", "INFO")]
    return []
