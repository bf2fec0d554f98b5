"""Shared pieces of the experiments: scenario variants, parallel runs, sinusoid fits."""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import os
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from hil.config import CONFIG_DIR, Scenario, load_scenario
from hil.experiments.lag import Lag, lag_by_xcorr
from plant.as_built import built_actuator
from plant.config import ActuatorParams

__all__ = [
    "Lag",
    "base_scenario",
    "chunks",
    "deep_update",
    "fit_sinusoid",
    "lag_by_xcorr",
    "parallel_map",
    "true_actuator",
    "write_json",
]

T = TypeVar("T")
R = TypeVar("R")


def base_scenario(name: str = "single_joint.yaml") -> Scenario:
    return load_scenario(CONFIG_DIR / name)


def true_actuator(scenario: Scenario, joint: str) -> ActuatorParams:
    """The actuator the plant runs for ``joint``: the as-built one (``plant.as_built``) or the
    data sheet's when off. For scoring an experiment, never for a controller."""
    nominal = scenario.actuator(joint)
    built = scenario.plant.as_built
    return nominal if built is None else built_actuator(nominal, joint, built)[0]


def deep_update(model: Any, changes: dict[str, Any]) -> Any:
    """Copy a frozen pydantic model with nested ``{"a.b.c": value}`` changes, re-validated."""
    data = model.model_dump()
    for dotted, value in changes.items():
        d = data
        parts = dotted.split(".")
        for p in parts[:-1]:
            d = d[p]
        d[parts[-1]] = value.model_dump() if hasattr(value, "model_dump") else value
    return type(model).model_validate(data)


def parallel_map(fn: Callable[[T], R], items: Sequence[T], workers: int | None = None) -> list[R]:
    """Map over processes started with ``spawn`` (never fork: Zenoh/MuJoCo state)."""
    n = workers or min(len(items), os.cpu_count() or 1)
    if n <= 1 or len(items) <= 1:
        return [fn(x) for x in items]
    ctx = mp.get_context("spawn")
    with ctx.Pool(n) as pool:
        return pool.map(fn, items, chunksize=1)


def fit_sinusoid(t_s: np.ndarray, x: np.ndarray, freq_hz: float) -> complex:
    """Least-squares complex amplitude of ``x`` at ``freq_hz`` (with an offset term):
    x ≈ c + Re(A e^{jωt}); returns A (its angle is the phase, rad)."""
    w = 2 * math.pi * freq_hz
    sel = np.isfinite(x)
    M = np.column_stack([np.cos(w * t_s[sel]), -np.sin(w * t_s[sel]), np.ones(sel.sum())])
    (a, b, _), *_ = np.linalg.lstsq(M, x[sel], rcond=None)
    return complex(a, b)


def write_json(path: Path, data: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2, sort_keys=True, default=float))


def chunks(xs: Iterable[T], n: int) -> list[list[T]]:
    xs = list(xs)
    return [xs[i : i + n] for i in range(0, len(xs), n)]
