"""Reading a saved recording back with Rerun's own reader (``rerun.chunk.RrdReader``), for
checks and offline analysis.

An ``.rrd`` of a run holds two stores: the recording (the data) and the blueprint (the
layout, kind ``blueprint``); a file without a footer (a viewer or process killed while
writing) is read up to its last complete message. :func:`read_recording` gives every entity
of the first: its
static components and, per component, the times (s) and values of its rows in time order;
:func:`read_blueprint` the blueprint store's entities the same way.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hil.telemetry.config import TIMELINE


@dataclass
class Entity:
    """One entity: ``static[component]`` (the instances of its static row) and
    ``temporal[component] = (times_s, rows)`` (each row the instances logged at that time)."""

    static: dict[str, list[Any]] = field(default_factory=dict)
    temporal: dict[str, tuple[np.ndarray, list[list[Any]]]] = field(default_factory=dict)

    def times(self, component: str) -> np.ndarray:
        return self.temporal[component][0] if component in self.temporal else np.empty(0)

    def rows(self, component: str) -> list[list[Any]]:
        return self.temporal[component][1] if component in self.temporal else []


def _read(stream: Any, timeline: str) -> dict[str, Entity]:
    parts: dict[str, dict[str, list[tuple[np.ndarray, list[list[Any]]]]]] = {}
    out: dict[str, Entity] = {}
    for chunk in stream.to_chunks():
        path = str(chunk.entity_path)
        ent = out.setdefault(path, Entity())
        rb = chunk.to_record_batch()
        names = rb.schema.names
        components = [n for n in names if ":" in n]
        if chunk.is_static:
            for c in components:
                rows = rb.column(names.index(c)).to_pylist()
                ent.static[c] = rows[-1] if rows else []
            continue
        if timeline not in names:
            continue
        t = rb.column(names.index(timeline)).cast("int64").to_numpy(zero_copy_only=False) * 1e-9
        for c in components:
            parts.setdefault(path, {}).setdefault(c, []).append(
                (t, rb.column(names.index(c)).to_pylist())
            )
    for path, comps in parts.items():
        for c, pieces in comps.items():
            t = np.concatenate([p[0] for p in pieces])
            rows = [r for p in pieces for r in p[1]]
            order = np.argsort(t, kind="stable")
            out[path].temporal[c] = (t[order], [rows[i] for i in order])
    return out


def read_recording(path: Path, timeline: str = TIMELINE) -> dict[str, Entity]:
    """Every entity of the recording store of ``path``, by entity path (``/world/...``)."""
    import rerun.chunk as rc

    return _read(rc.RrdReader(str(path)).stream(), timeline)


def read_blueprint(path: Path) -> dict[str, Entity]:
    """The blueprint store of ``path`` (empty if the file has none); its rows are on the
    ``blueprint`` timeline."""
    import rerun.chunk as rc

    reader = rc.RrdReader(str(path))
    stores = reader.blueprints()
    return _read(reader.stream(store=stores[0]), "blueprint") if stores else {}


def blueprint_views(path: Path) -> dict[str, str]:
    """The views of the blueprint of ``path``: display name → view class (``3D``,
    ``TimeSeries``, ``TextLog``, …)."""
    out = {}
    for e in read_blueprint(path).values():
        name, kind = e.rows("ViewBlueprint:display_name"), e.rows("ViewBlueprint:class_identifier")
        if name and kind:
            out[str(name[-1][0])] = str(kind[-1][0])
    return out


def read_scalar_series(path: Path) -> dict[str, np.ndarray]:
    """Every scalar series of a saved recording, by entity path, in time order."""
    return {
        p: np.array([r[0] if r else np.nan for r in e.rows("Scalars:scalars")])
        for p, e in read_recording(path).items()
        if "Scalars:scalars" in e.temporal
    }
