"""Compile the DBC's messages into hot-path ``struct`` codecs (used by :mod:`bus.can.codec`).

Every message becomes a :class:`MessageCodec`: a :class:`struct.Struct` and, generated from
the DBC at import, one ``pack`` and one ``unpack`` function with the signal names, scales,
raw bounds and INVALID values written in as constants — no per-signal Python objects on the
hot path (each also in a positional form without dicts: ``pack_values``, ``unpack_values``).
Their meaning is exactly :meth:`Sig.to_raw` / :meth:`Sig.to_phys` applied to every signal in
byte order (tests check both against cantools and against that reference):

* float signals: ``float(v)`` (scale must be 1);
* unsigned signals of scale 1: ``int(v)`` (truncates, as cantools does for integers);
* every other signal: NaN → INVALID (the most negative raw value), else
  ``round(v / scale)`` (half to even; ``_rne`` in the generated module) saturated at
  ``[-max, max]`` (signed) or ``[0, max]``;
* decoding: INVALID of a signed scaled signal → NaN, else ``raw * scale``; floats as read.

A signal missing from the values of ``pack`` encodes as 0.
"""

from __future__ import annotations

import hashlib
import math
import struct
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, cast

import cantools

PROJECT_DBC = Path(str(resources.files("bus.can") / "protocol" / "humanoid_hil.dbc"))
GENERATED = Path(__file__).with_name("codec_generated.py")  # bus.can.codec_generated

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


def _pack_source(sigs: tuple[Sig, ...], n: int) -> str:
    """``pack_values_<n>(v0, v1, …)`` (the signals' values in byte order) and
    ``pack_<n>(values)`` (a dict by name, missing signals 0), which calls it."""
    params = ", ".join(f"v{i}: float" for i in range(len(sigs)))  # native doubles compiled
    body = [f"def pack_values_{n}({params}) -> bytes:"]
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
                f"        {r} = _rne({v} / {s.scale!r})",
                f"        if {r} < {lo}:",
                f"            {r} = {lo}",
                f"        elif {r} > {hi}:",
                f"            {r} = {hi}",
            ]
            args.append(r)
    body.append(f"    return _pack_{n}({', '.join(args)})")
    gets = ", ".join(f"get({s.name!r}, 0)" for s in sigs)
    body += ["", "", f"def pack_{n}(values):", "    get = values.get"]
    body.append(f"    return pack_values_{n}({gets})")
    return "\n".join(body)


def _unpack_source(sigs: tuple[Sig, ...], n: int) -> str:
    """``unpack_<n>(data)`` (a dict by name) and ``unpack_values_<n>(data)`` (the physical
    values in byte order, a tuple): the same expressions, in two containers."""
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
            f"def unpack_{n}(data):",
            f"    ({raws},) = _unpack_{n}(data)",
            "    return {",
            *(f"        {s.name!r}: {e}," for s, e in zip(sigs, exprs, strict=True)),
            "    }",
            "",
            "",
            # typed raw values: compiled, the comparisons and products are native, not boxed
            f"def unpack_values_{n}(data: bytes) -> tuple[float, ...]:",
            f"    raw = _unpack_{n}(data)",
            *(
                f"    r{i}: {'float' if s.is_float else 'int'} = raw[{i}]"
                for i, s in enumerate(sigs)
            ),
            "    return (",
            *(f"        {e}," for e in exprs),
            "    )",
        ]
    )


@dataclass(frozen=True)
class _Message:
    """One DBC message's layout, checked (see :func:`_messages`)."""

    name: str
    frame_id: int
    length: int
    is_fd: bool
    fmt: str
    signals: tuple[Sig, ...]


def _messages(db: cantools.database.Database) -> list[_Message]:
    """Byte-aligned little-endian signals only: the DBC is written that way on purpose."""
    out = []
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
        out.append(_Message(m.name, m.frame_id, m.length, bool(m.is_fd), fmt, tuple(sigs)))
    return out


def _groups(messages: list[_Message]) -> dict[tuple[str, tuple[Sig, ...]], int]:
    """One function set per distinct (layout, signals), numbered in order of appearance."""
    groups: dict[tuple[str, tuple[Sig, ...]], int] = {}
    for m in messages:
        groups.setdefault((m.fmt, m.signals), len(groups))
    return groups


def generate_module(db: cantools.database.Database, dbc_sha256: str, dbc_name: str) -> str:
    """The source of :mod:`bus.can.codec_generated`: every function set of ``db``, its struct
    layouts, ``LAYOUTS`` (message name → set) and ``DBC_SHA256`` (of the DBC's bytes)."""
    messages = _messages(db)
    groups = _groups(messages)
    out = [
        f'"""Generated by ``python -m bus.can.codec_compile`` from ``{dbc_name}``: do not edit.',
        "",
        "The pack/unpack functions of every message layout (semantics: bus.can.codec_compile).",
        '"""',
        "",
        "import math",
        "import struct",
        "from typing import Final",
        "",
        f"DBC_SHA256 = {dbc_sha256!r}",
        "_nan: Final = math.nan",
        "",
        "",
        "def _rne(x: float) -> int:",
        '    """``round(x)``: half to even, OverflowError for ±inf (math.floor raises it)."""',
        "    f = math.floor(x)",
        "    d = x - f",
        "    if d > 0.5 or (d == 0.5 and f & 1):",
        "        return f + 1",
        "    return f",
    ]
    for (fmt, sigs), n in groups.items():
        out += ["", "", f"_S{n}: Final = struct.Struct({fmt!r})", f"_pack_{n}: Final = _S{n}.pack"]
        out += [f"_unpack_{n}: Final = _S{n}.unpack", "", ""]
        out += [_pack_source(sigs, n), "", "", _unpack_source(sigs, n)]
    out += ["", "", "LAYOUTS = {"]
    out += [f"    {m.name!r}: {groups[(m.fmt, m.signals)]}," for m in messages]
    out += ["}", ""]
    return "\n".join(out)


@dataclass(frozen=True)
class MessageCodec:
    """One DBC message: a struct layout, its signals in byte order, generated pack/unpack.

    ``pack(values)`` / ``unpack(data)`` work on dicts by signal name; ``pack_values(*v)`` /
    ``unpack_values(data)`` on the values in the order of ``names`` (no dict: the hot path).
    ``pack`` calls ``pack_values``; ``unpack`` and ``unpack_values`` share their expressions.
    ``source`` is the generated text of the four.
    """

    name: str
    length: int
    is_fd: bool
    layout: struct.Struct
    signals: tuple[Sig, ...]
    pack: Callable[[dict[str, float]], bytes] = field(repr=False, compare=False)
    unpack: Callable[[bytes], dict[str, float]] = field(repr=False, compare=False)
    pack_values: Callable[..., bytes] = field(repr=False, compare=False)
    unpack_values: Callable[[bytes], tuple[float, ...]] = field(repr=False, compare=False)
    source: str = field(repr=False, compare=False)
    names: tuple[str, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "names", tuple(s.name for s in self.signals))

    def pack_reference(self, values: dict[str, float]) -> bytes:
        """The same as :meth:`pack`, signal by signal (slow; for tests)."""
        return self.layout.pack(*(s.to_raw(values.get(s.name, 0)) for s in self.signals))

    def unpack_reference(self, data: bytes) -> dict[str, float]:
        """The same as :meth:`unpack`, signal by signal (slow; for tests)."""
        raws = self.layout.unpack(data)
        return {s.name: s.to_phys(r) for s, r in zip(self.signals, raws, strict=True)}


def compile_database(
    db: cantools.database.Database, generated: dict[str, Any] | None = None
) -> dict[int, MessageCodec]:
    """Every message of ``db`` by frame id, its functions taken from ``generated`` (the
    namespace of a module :func:`generate_module` wrote for ``db``; None: generate and
    execute it now)."""
    if generated is None:
        source = generate_module(db, "", "<memory>")
        generated = {}
        exec(compile(source, "<bus.can.codec_compile>", "exec"), generated)
    messages = _messages(db)
    groups = _groups(messages)
    table: dict[int, MessageCodec] = {}
    for m in messages:
        n = groups[(m.fmt, m.signals)]
        layout = generated.get(f"_S{n}")
        if (
            generated["LAYOUTS"].get(m.name) != n
            or not isinstance(layout, struct.Struct)
            or layout.format != m.fmt
        ):
            raise ValueError(f"{m.name}: the generated codecs do not match the DBC")
        table[m.frame_id] = MessageCodec(
            m.name, m.length, m.is_fd, layout, m.signals,
            pack=generated[f"pack_{n}"], unpack=generated[f"unpack_{n}"],
            pack_values=generated[f"pack_values_{n}"],
            unpack_values=generated[f"unpack_values_{n}"],
            source=_pack_source(m.signals, n) + "\n\n\n" + _unpack_source(m.signals, n),
        )  # fmt: skip
    return table


def dbc_sha256(path: Path = PROJECT_DBC) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def generated_source(path: Path = PROJECT_DBC) -> str:
    """What :data:`GENERATED` must contain for the DBC at ``path``."""
    db = cast(cantools.database.Database, cantools.database.load_file(str(path)))
    return generate_module(db, dbc_sha256(path), f"bus/can/protocol/{path.name}")


if __name__ == "__main__":  # python -m bus.can.codec_compile: regenerate bus/can/codec_generated.py
    GENERATED.write_text(generated_source())
    print(f"wrote {GENERATED}", file=sys.stderr)
