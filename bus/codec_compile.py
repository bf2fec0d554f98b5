"""Compile the DBC's messages into hot-path ``struct`` codecs (used by :mod:`bus.codec`).

Every message becomes a :class:`MessageCodec`: a :class:`struct.Struct` and, generated from
the DBC at import, one ``pack`` and one ``unpack`` function with the signal names, scales,
raw bounds and INVALID values written in as constants — no per-signal Python objects on the
hot path (each also in a positional form without dicts: ``pack_values``, ``unpack_values``).
Their meaning is exactly :meth:`Sig.to_raw` / :meth:`Sig.to_phys` applied to every signal in
byte order (tests check both against cantools and against that reference):

* float signals: ``float(v)`` (scale must be 1);
* unsigned signals of scale 1: ``int(v)`` (truncates, as cantools does for integers);
* every other signal: NaN → INVALID (the most negative raw value), else
  ``round(v / scale)`` (half to even) saturated at ``[-max, max]`` (signed) or ``[0, max]``;
* decoding: INVALID of a signed scaled signal → NaN, else ``raw * scale``; floats as read.

A signal missing from the values of ``pack`` encodes as 0.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass, field

import cantools

_FMT = {(8, False): "B", (16, False): "H", (32, False): "I", (8, True): "b", (16, True): "h"}
_FMT[(32, True)] = "i"


@dataclass(frozen=True)
class Sig:
    """One signal of a message (the reference semantics of the generated code)."""

    name: str
    scale: float
    signed: bool
    bits: int
    is_float: bool

    @property
    def invalid(self) -> int:
        """The raw value NaN encodes to (signed scaled signals)."""
        return -(1 << (self.bits - 1))

    @property
    def raw_bounds(self) -> tuple[int, int]:
        hi = (1 << (self.bits - 1)) - 1 if self.signed else (1 << self.bits) - 1
        return (-hi if self.signed else 0), hi

    @property
    def plain_int(self) -> bool:
        return not self.is_float and self.scale == 1 and not self.signed

    def to_raw(self, value: float) -> int | float:
        if self.is_float:
            return float(value)
        if self.plain_int:
            return int(value)
        if math.isnan(value):
            return self.invalid
        lo, hi = self.raw_bounds
        return min(max(round(value / self.scale), lo), hi)

    def to_phys(self, raw: int | float) -> float:
        if self.is_float:
            return float(raw)
        if self.signed and raw == self.invalid:
            return math.nan
        return raw * self.scale


def _pack_source(sigs: tuple[Sig, ...]) -> str:
    """``pack_values(v0, v1, …)`` (the signals' values in byte order) and ``pack(values)``
    (a dict by name, missing signals 0), which calls it."""
    params = ", ".join(f"v{i}" for i in range(len(sigs)))
    body = [f"def pack_values({params}):"]
    args = []
    for i, s in enumerate(sigs):
        v, r = f"v{i}", f"r{i}"
        if s.is_float:
            args.append(f"float({v})")
        elif s.plain_int:
            args.append(f"int({v})")
        else:
            lo, hi = s.raw_bounds
            body += [
                f"    if {v} != {v}:",
                f"        {r} = {s.invalid}",
                "    else:",
                f"        {r} = _round({v} / {s.scale!r})",
                f"        if {r} < {lo}:",
                f"            {r} = {lo}",
                f"        elif {r} > {hi}:",
                f"            {r} = {hi}",
            ]
            args.append(r)
    body.append(f"    return _pack({', '.join(args)})")
    gets = ", ".join(f"get({s.name!r}, 0)" for s in sigs)
    body += ["", "", "def pack(values):", "    get = values.get", f"    return pack_values({gets})"]
    return "\n".join(body)


def _unpack_source(sigs: tuple[Sig, ...]) -> str:
    """``unpack(data)`` (a dict by name) and ``unpack_values(data)`` (the physical values in
    byte order, a tuple): the same expressions, in two containers."""
    raws = ", ".join(f"r{i}" for i in range(len(sigs)))
    exprs = []
    for i, s in enumerate(sigs):
        r = f"r{i}"
        if s.is_float:
            exprs.append(f"float({r})")
        elif s.signed:
            exprs.append(f"_nan if {r} == {s.invalid} else {r} * {s.scale!r}")
        else:
            exprs.append(f"{r} * {s.scale!r}")
    return "\n".join(
        [
            "def unpack(data):",
            f"    ({raws},) = _unpack(data)",
            "    return {",
            *(f"        {s.name!r}: {e}," for s, e in zip(sigs, exprs, strict=True)),
            "    }",
            "",
            "",
            "def unpack_values(data):",
            f"    ({raws},) = _unpack(data)",
            "    return (",
            *(f"        {e}," for e in exprs),
            "    )",
        ]
    )


def _build(source: str, name: str, env: dict[str, object]) -> dict[str, object]:
    """Execute ``source``; returns the namespace it defined (``env`` included)."""
    namespace = dict(env)
    exec(compile(source, f"<codec {name}>", "exec"), namespace)
    return namespace


@dataclass(frozen=True)
class MessageCodec:
    """One DBC message: a struct layout, its signals in byte order, generated pack/unpack.

    ``pack(values)`` / ``unpack(data)`` work on dicts by signal name; ``pack_values(*v)`` /
    ``unpack_values(data)`` on the values in the order of ``names`` (no dict: the hot path).
    ``pack`` calls ``pack_values``; ``unpack`` and ``unpack_values`` share their expressions.
    """

    name: str
    length: int
    is_fd: bool
    layout: struct.Struct
    signals: tuple[Sig, ...]
    names: tuple[str, ...] = field(init=False, repr=False, compare=False)
    source: str = field(init=False, repr=False, compare=False)
    pack: Callable[[dict[str, float]], bytes] = field(init=False, repr=False, compare=False)
    unpack: Callable[[bytes], dict[str, float]] = field(init=False, repr=False, compare=False)
    pack_values: Callable[..., bytes] = field(init=False, repr=False, compare=False)
    unpack_values: Callable[[bytes], tuple[float, ...]] = field(
        init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        names = tuple(s.name for s in self.signals)
        pack_src, unpack_src = _pack_source(self.signals), _unpack_source(self.signals)
        env: dict[str, object] = {"_pack": self.layout.pack, "_unpack": self.layout.unpack}
        env.update(_round=round, _nan=math.nan)
        packs, unpacks = _build(pack_src, self.name, env), _build(unpack_src, self.name, env)
        fns = {
            "names": names,
            "source": pack_src + "\n\n\n" + unpack_src,
            "pack": packs["pack"],
            "pack_values": packs["pack_values"],
            "unpack": unpacks["unpack"],
            "unpack_values": unpacks["unpack_values"],
        }
        for k, v in fns.items():
            object.__setattr__(self, k, v)

    def pack_reference(self, values: dict[str, float]) -> bytes:
        """The same as :meth:`pack`, signal by signal (slow; for tests)."""
        return self.layout.pack(*(s.to_raw(values.get(s.name, 0)) for s in self.signals))

    def unpack_reference(self, data: bytes) -> dict[str, float]:
        """The same as :meth:`unpack`, signal by signal (slow; for tests)."""
        raws = self.layout.unpack(data)
        return {s.name: s.to_phys(r) for s, r in zip(self.signals, raws, strict=True)}


def compile_database(db: cantools.database.Database) -> dict[int, MessageCodec]:
    """Byte-aligned little-endian signals only: the DBC is written that way on purpose."""
    table: dict[int, MessageCodec] = {}
    for m in db.messages:
        fmt, sigs, pos = "<", [], 0
        for s in sorted(m.signals, key=lambda s: s.start):
            if s.start != pos or s.byte_order != "little_endian" or s.length % 8:
                raise ValueError(f"{m.name}.{s.name}: codec needs byte-aligned little-endian")
            if s.is_float and s.scale != 1:
                raise ValueError(f"{m.name}.{s.name}: float signals must have scale 1")
            if not s.name.isidentifier():
                raise ValueError(f"{m.name}.{s.name}: signal names must be identifiers")
            fmt += "f" if s.is_float else _FMT[(s.length, s.is_signed)]
            sigs.append(Sig(s.name, float(s.scale), s.is_signed, s.length, s.is_float))
            pos += s.length
        if pos != 8 * m.length:
            raise ValueError(f"{m.name}: signals cover {pos} bits of {8 * m.length}")
        table[m.frame_id] = MessageCodec(
            m.name, m.length, bool(m.is_fd), struct.Struct(fmt), tuple(sigs)
        )
    return table
