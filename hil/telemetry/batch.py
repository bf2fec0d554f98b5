"""Many entities' columns on one time index, sent to Rerun as one Arrow record batch.

``rr.send_columns`` costs a fixed ~0.1 ms per call (Python glue) whatever its length, and an
archetype's ``.columns(...)`` as much again; a flush of the whole body touches ~350 entities
(the series, every link's transform, the overlays), so the sink gathers each flush's columns
per time index here, as plain Arrow arrays in the layout of Rerun's component types, and
sends them with one ``rr.send_record_batch`` (Rerun splits it into one chunk per entity).
Each column's Arrow field (its ``rerun:*`` metadata) is made once per entity, component and
type and reused by every later flush. :class:`Columns` without times is static: one row per
entity (styles, names), sent as static chunks.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr

from hil.telemetry.config import TIMELINE

_INDEX_META = {b"rerun:kind": b"index", b"rerun:index_name": TIMELINE.encode()}

SCALARS = rr.Scalars.descriptor_scalars()
TRANSLATION = rr.Transform3D.descriptor_translation()
QUATERNION = rr.Transform3D.descriptor_quaternion()
POSITIONS = rr.Points3D.descriptor_positions()
ORIGINS = rr.Arrows3D.descriptor_origins()
VECTORS = rr.Arrows3D.descriptor_vectors()
STRIPS = rr.LineStrips3D.descriptor_strips()


_ITEM = pa.field("item", pa.float32(), nullable=False)
VEC = {3: pa.list_(_ITEM, 3), 4: pa.list_(_ITEM, 4)}
"""Rerun's vector components (positions, vectors, translations, quaternions): exactly the
Arrow types its component batches make, or the viewer refuses them."""
STRIP = pa.list_(pa.field("item", VEC[3], nullable=False))


_FIELDS: dict[tuple[str, str, pa.DataType], pa.Field] = {}
"""Every column's field so far, by entity, component and Arrow type."""


def _field(entity: str, d: Any, kind: pa.DataType) -> pa.Field:
    key = (entity, d.component, kind)
    f = _FIELDS.get(key)
    if f is None:
        meta = {b"rerun:kind": b"data", b"rerun:entity_path": entity.encode(),
                b"rerun:component": d.component.encode()}  # fmt: skip
        if d.archetype:
            meta[b"rerun:archetype"] = d.archetype.encode()
        if d.component_type:
            meta[b"rerun:component_type"] = d.component_type.encode()
        f = _FIELDS[key] = pa.field(f"{entity}:{d.component}", kind, metadata=meta)
    return f


def _fixed(values: np.ndarray, width: int) -> pa.FixedSizeListArray:
    """``(n, width)`` floats as Rerun's vector components (float32 lists of ``width``)."""
    flat = pa.array(np.ascontiguousarray(values, dtype=np.float32).reshape(-1), pa.float32())
    return pa.FixedSizeListArray.from_arrays(flat, type=VEC[width])


def _offsets(lengths: Sequence[int] | np.ndarray) -> pa.Array:
    return pa.array(np.concatenate([[0], np.cumsum(lengths)]).astype(np.int32))


class Columns:
    """Component columns of any entities at the times ``t_s`` (s), one row per time; with
    ``t_s`` None, static columns of one row each."""

    def __init__(self, t_s: np.ndarray | None) -> None:
        self.static = t_s is None
        self.t_s = np.zeros(1) if t_s is None else np.asarray(t_s, dtype=np.float64)
        self.fields: list[pa.Field] = []
        self.arrays: list[pa.Array] = []

    def _put(self, entity: str, d: Any, arr: pa.Array) -> None:
        if len(arr) != self.t_s.size:
            raise ValueError(f"{entity} {d.component}: {len(arr)} rows for {self.t_s.size}")
        self.fields.append(_field(entity, d, arr.type))
        self.arrays.append(arr)

    def add(self, entity: str, columns: Iterable[Any]) -> None:
        """``columns``: ``rr.ComponentColumn``\\ s (e.g. an archetype's ``.columns(...)``),
        each with one row per time."""
        for col in columns:
            self._put(entity, col.component_descriptor(), col.as_arrow_array())

    def archetype(self, entity: str, archetype: Any) -> None:
        """A static archetype's components (e.g. ``rr.SeriesLines(names=...)``), one row."""
        for batch in archetype.as_component_batches():
            arr = batch.as_arrow_array()
            one = pa.ListArray.from_arrays(pa.array([0, len(arr)], pa.int32()), arr)
            self._put(entity, batch.component_descriptor(), one)

    def texts(self, entity: str, d: Any, texts: Sequence[str]) -> None:
        """One string component per row (a series' name, a text log's text)."""
        self._put(entity, d, pa.array(texts, pa.utf8()))

    def scalars(self, entity: str, values: np.ndarray) -> None:
        """One scalar per row (a time series; NaN: a gap)."""
        self._put(entity, SCALARS, pa.array(np.asarray(values, dtype=np.float64)))

    def many_scalars(self, entities: Sequence[str], values: np.ndarray) -> None:
        """:meth:`scalars` of many entities, ``values`` ``(len(entities), rows)``: one Arrow
        array, sliced per entity."""
        rows = values.shape[1]
        flat = pa.array(np.ascontiguousarray(values, dtype=np.float64).reshape(-1))
        for i, entity in enumerate(entities):
            self._put(entity, SCALARS, flat.slice(i * rows, rows))

    def many_vectors(self, entities: Sequence[str], d: Any, values: np.ndarray) -> None:
        """:meth:`vectors` (every row present) of many entities, ``values`` ``(rows,
        len(entities), width)``: one Arrow array, sliced per entity."""
        rows, _, width = values.shape
        all_rows = _fixed(np.swapaxes(values, 0, 1).reshape(-1, width), width)
        for i, entity in enumerate(entities):
            self._put(entity, d, all_rows.slice(i * rows, rows))

    def vectors(
        self, entity: str, d: Any, values: np.ndarray, present: np.ndarray | None = None
    ) -> None:
        """One 3- or 4-vector per row of ``values`` (``(rows, width)``); with ``present``,
        rows where it is False get an empty batch (nothing drawn) and their values are
        ignored."""
        width = values.shape[1]
        if present is None:
            self._put(entity, d, _fixed(values, width))
            return
        inner = _fixed(values[present], width)
        self._put(entity, d, pa.ListArray.from_arrays(_offsets(present.astype(np.int32)), inner))

    def strips(self, entity: str, strips: Sequence[np.ndarray | None]) -> None:
        """One line strip (``(points, 3)``) per row, or nothing for None."""
        present = [s for s in strips if s is not None]
        points = _fixed(np.vstack(present) if present else np.empty((0, 3)), 3)
        one = pa.ListArray.from_arrays(_offsets([len(s) for s in present]), points, type=STRIP)
        lengths = [0 if s is None else 1 for s in strips]
        self._put(entity, STRIPS, pa.ListArray.from_arrays(_offsets(lengths), one))

    def strip_rows(self, entity: str, strips: np.ndarray) -> None:
        """One line strip per row, all of the same length: ``(rows, points, 3)``."""
        rows, k = strips.shape[0], strips.shape[1]
        points = _fixed(strips.reshape(-1, 3), 3)
        one = pa.ListArray.from_arrays(_offsets(np.full(rows, k)), points, type=STRIP)
        self._put(entity, STRIPS, pa.ListArray.from_arrays(_offsets(np.ones(rows, np.int32)), one))

    def send(self, rec: rr.RecordingStream) -> None:
        if not self.arrays or self.t_s.size == 0:
            return
        if self.static:
            batch = pa.RecordBatch.from_arrays(self.arrays, schema=pa.schema(self.fields))
            rr.send_record_batch(batch, recording=rec, index=None)
            return
        ns = np.round(self.t_s * 1e9).astype(np.int64)
        index = pa.array(ns, type=pa.duration("ns"))
        schema = pa.schema([pa.field(TIMELINE, index.type, metadata=_INDEX_META), *self.fields])
        rr.send_record_batch(
            pa.RecordBatch.from_arrays([index, *self.arrays], schema=schema), recording=rec
        )
