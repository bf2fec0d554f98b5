"""``hil profile``: callgrind instructions per control tick, in total and per node.

For the single joint (``configs/single_joint.yaml``) and the whole body
(``configs/scenarios/stance.yaml``), in the in-process lockstep runtime, each case runs in a
child Python process under ``valgrind --tool=callgrind``. Instruction counts (callgrind's
``Ir`` event: guest instructions executed) are repeatable whatever else the machine does,
unlike wall time; they count the instructions of every library the tick runs (numpy,
MuJoCo, Pinocchio, piqp, the native module, the interpreter itself).

How instructions are attributed to nodes, in one callgrind run per case:

* A tiny C file (:data:`SHIM_SOURCE`, written beside the results and compiled with the
  machine's C compiler against ``<valgrind/callgrind.h>``) holds callgrind's client requests
  (start/stop instrumentation, zero and dump the counters under a name) and one trampoline
  C function per node, ``hil_profile_slot_NN``, that calls a Python callable through
  ``PyObject_Call``. The lockstep loop's ``tick_hook`` (:class:`NodeAttribution`) routes
  every node's ``tick(k)`` and the trace's ``add_rows`` through its own trampoline, so the
  *inclusive* cost callgrind records for the calls to ``hil_profile_slot_NN`` is exactly the
  instructions of that node's ticks (plus the one C-level call of the tick, a few hundred
  instructions: ``raw.slot_call_overhead``).
* Start-up is left out: valgrind starts with instrumentation off (``--instr-atstart=no``);
  the first node's wrapper starts it and zeroes the counters at tick ``warmup_ticks``, and
  the trace's wrapper dumps them (``Client Request: loop``) after the last tick. That dump's
  ``totals:`` is every instruction of the measured ticks, loop included.
* What the wrappers themselves cost outside the trampolines (the ctypes call) is measured in
  the same process on a no-op callable (``Client Request: calibration``) and subtracted from
  the total, so ``total`` is the loop as it runs unprofiled and ``loop_overhead = total -
  sum(nodes)`` is what the loop does between node calls (the list of rows, the telemetry
  sink's flush every 500 ticks). The calibration calls its wrapper from interpreted code, so
  ``total`` and ``loop_overhead`` are good to a few hundred instructions per tick (it can
  come out slightly negative); the node figures are exact.

Counts repeat from run to run: the profiled child runs with ``PYTHONHASHSEED=0``, and the
heap is collected and frozen (:func:`gc.freeze`) just before counting starts, so that the
collections inside the window depend on the ticks alone, not on what start-up left (a full
collection of start-up's heap, which an unprofiled run does now and then, is left out: it
cost the whole-body PC ~3 % of its instructions). Two runs of one tree give the same counts
to the instruction; a change elsewhere in the process (another module's size) still moves
them by up to ~0.2 % (heap layout). They also depend on which ticks are measured (the
controllers' operating point): compare runs of the same length.

``OUT/profile.json``::

    {"tool": "callgrind", "valgrind": "valgrind-3.19.0", "event": "Ir", "build": "pure",
     "unit": "instructions per control tick (mean over the measured ticks)",
     "cases": {"single_joint": CASE, "whole_body": CASE}}

    CASE = {"config": "configs/single_joint.yaml", "runtime": "inprocess",
            "control_hz": 1000.0, "warmup_ticks": 500, "ticks": 2000,
            "instructions_per_tick": {"total": float, "loop_overhead": float,
                                      "nodes": {"plant": float, "boards/<bus>": float, ...,
                                                "pc": float, "trace": float}},
            "raw": {"loop_instructions": int, "wrapped_calls_per_tick": int,
                    "wrapper_overhead_per_call": float, "slot_call_overhead": float,
                    "calibration_calls": int, "slots": {"plant": "hil_profile_slot_00", ...}},
            "files": {"loop": path, "calibration": path, "valgrind_log": path},
            "trace_sha256": str, "numpy_cpu_features": [str, ...], "wall_s": float}

Everything in ``instructions_per_tick`` is in instructions per control tick; ``raw`` holds
the measured counts the figures come from (instructions, and instructions per call).

``numpy_cpu_features``: the CPU features numpy saw in the profiled child. Valgrind's CPU has
no AVX-512, so on an AVX-512 host numpy's float64 ``tanh``/``arctanh``/``exp`` (which the
plant's native actuators call, bit for bit) run their AVX2 kernels there, which differ from the
AVX-512 ones in the last bit: ``trace_sha256`` is that of an unprofiled run with the missing
dispatch targets disabled (``NPY_DISABLE_CPU_FEATURES``), and the counts are those of the
AVX2 kernels.
"""

from __future__ import annotations

import ctypes
import gc
import json
import os
import re
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rich.table import Table

from bus.errors import HilError
from hil.machine import cpu_model

REPO = Path(__file__).resolve().parent.parent
#: The cases ``hil profile`` measures: scenario file, warm-up ticks, measured ticks.
CASES: dict[str, tuple[str, int, int]] = {
    "single_joint": ("configs/single_joint.yaml", 500, 2000),
    "whole_body": ("configs/scenarios/stance.yaml", 50, 200),
}
TELEMETRY_CASES: dict[str, tuple[str, int, int]] = {
    "whole_body_1000": ("configs/scenarios/stance.yaml", 999, 1000),
    "whole_body_1000_telemetry": ("configs/scenarios/stance.yaml", 999, 1000),
    "whole_body_steady_telemetry": ("configs/scenarios/stance.yaml", 1999, 1000),
}
"""``hil profile --telemetry``: the whole body without and with ``--rerun save`` (a case
named ``*_telemetry``) over the same ticks, ``999 … 1998``: the loop's sink flushes after
ticks 999 and 1499 fall among them (the one after the last measured tick does not), so the
telemetry of 1000 ticks is counted in the 1000 ticks, the sink's first send (after tick
999) included; ``whole_body_steady_telemetry`` counts ticks ``1999 … 2998``, a send after
the first. The difference of a telemetry case's total and ``whole_body_1000``'s is the
telemetry's instructions per tick, its threads included (callgrind counts every thread)."""
N_SLOTS = 16  # trampolines in the shim: nodes of one run, the trace and the calibration
CALIBRATION_CALLS = 2000
SLOT_FN = "hil_profile_slot_{:02d}"
LOOP_DUMP = "loop"
CALIBRATION_DUMP = "calibration"

#: The C side: callgrind's client requests and the per-node trampolines. ``PyObject_Call``
#: and ``PyList_SetItem`` resolve against the running interpreter (as any extension module's
#: do), so only valgrind's header is needed, not Python's.
SHIM_SOURCE = r"""/* hil profile: callgrind client requests and per-node trampolines */
#include <valgrind/callgrind.h>

extern void *PyObject_Call(void *callable, void *args, void *kwargs);
extern int PyList_SetItem(void *list, long index, void *item);

int hil_profile_on_valgrind(void) { return RUNNING_ON_VALGRIND; }
void hil_profile_start(void) { CALLGRIND_START_INSTRUMENTATION; CALLGRIND_ZERO_STATS; }
void hil_profile_dump(const char *name) { CALLGRIND_DUMP_STATS_AT(name); }
void hil_profile_stop(void) { CALLGRIND_STOP_INSTRUMENTATION; }

/* out[0] = f(*args); -1 with the Python error set if f raised. */
#define SLOT(i)                                                                        \
    __attribute__((noinline)) int hil_profile_slot_##i(void *f, void *args, void *out) { \
        void *r = PyObject_Call(f, args, 0);                                           \
        if (!r) return -1;                                                             \
        PyList_SetItem(out, 0, r);                                                     \
        return 0;                                                                      \
    }
SLOT(00) SLOT(01) SLOT(02) SLOT(03) SLOT(04) SLOT(05) SLOT(06) SLOT(07)
SLOT(08) SLOT(09) SLOT(10) SLOT(11) SLOT(12) SLOT(13) SLOT(14) SLOT(15)

typedef int (*slot_fn)(void *, void *, void *);
static const slot_fn slots[] = {
    hil_profile_slot_00, hil_profile_slot_01, hil_profile_slot_02, hil_profile_slot_03,
    hil_profile_slot_04, hil_profile_slot_05, hil_profile_slot_06, hil_profile_slot_07,
    hil_profile_slot_08, hil_profile_slot_09, hil_profile_slot_10, hil_profile_slot_11,
    hil_profile_slot_12, hil_profile_slot_13, hil_profile_slot_14, hil_profile_slot_15,
};

/* Called from ctypes; the slot is a real C call so that callgrind sees it as a function
   (calls made directly by libffi are merged into libffi's own unnamed function). */
int hil_profile_call(int slot, void *f, void *args, void *out) {
    int r = slots[slot](f, args, out);
    __asm__ volatile("" ::: "memory");
    return r;
}
"""


class ProfileError(HilError):
    """The profile could not be taken (no valgrind or C compiler, a failed child run)."""


# --------------------------------------------------------------------------------------
# callgrind's output format


@dataclass
class CallgrindDump:
    """One callgrind output file (one dump): header and per-function costs.

    Costs are of the file's first event (``Ir``, instructions, by default): ``totals`` of
    every event, ``exclusive[fn]`` the instructions executed in ``fn`` itself,
    ``inclusive[fn]`` the instructions of every recorded call *to* ``fn`` including its
    callees (summed over call sites), ``calls[fn]`` the number of those calls (a call still
    running at the dump counts 0 calls, with its cost so far). Functions are keyed by name
    (callgrind's distinct functions of one name, e.g. ``(below main)``, are summed).
    """

    path: Path
    trigger: str = ""
    events: tuple[str, ...] = ()
    totals: dict[str, int] = field(default_factory=dict)
    exclusive: dict[str, int] = field(default_factory=dict)
    inclusive: dict[str, int] = field(default_factory=dict)
    calls: dict[str, int] = field(default_factory=dict)

    @property
    def total(self) -> int:
        """Instructions (the first event) of the whole dump."""
        return self.totals[self.events[0]] if self.events else 0


_NAME = re.compile(r"\((\d+)\)(?:\s(.*))?$")
_FN_KEYS = ("fn", "cfn")  # share one name-compression table (and fl/fi/fe/cfi/cfl another)


def parse_callgrind(path: Path) -> CallgrindDump:
    """Parse a callgrind output file (format version 1, name compression on or off)."""
    dump = CallgrindDump(Path(path))
    names: dict[str, str] = {}
    n_pos = 1
    fn = callee = ""
    pending_call: int | None = None  # the count of a ``calls=`` line (its cost line is next;
    # 0: calls still running at the dump)
    skip_next = False  # the position line after ``jump=``/``jcnd=`` (no costs of ours)
    summary: list[int] = []

    def name(value: str) -> str:
        m = _NAME.match(value)
        if m is None:
            return value
        if m.group(2) is not None:
            names[m.group(1)] = m.group(2)
        return names.get(m.group(1), f"({m.group(1)})")

    with open(path, encoding="utf-8", errors="replace") as f:
        for raw in f:
            line = raw.rstrip("\n")
            if not line:
                continue
            c = line[0]
            if c.isdigit() or c in "+-*" or line.startswith("0x"):
                if skip_next:
                    skip_next = False
                    continue
                parts = line.split()
                cost = int(parts[n_pos]) if len(parts) > n_pos else 0
                if pending_call is not None:
                    dump.inclusive[callee] = dump.inclusive.get(callee, 0) + cost
                    dump.calls[callee] = dump.calls.get(callee, 0) + pending_call
                    pending_call = None
                else:
                    dump.exclusive[fn] = dump.exclusive.get(fn, 0) + cost
                continue
            key, sep, value = line.partition("=")
            if sep and " " not in key and ":" not in key:
                if key == "fn":
                    fn = name(value)
                elif key == "cfn":
                    callee = name(value)
                elif key == "calls":
                    pending_call = int(value.split()[0])
                elif key in ("jump", "jcnd"):
                    skip_next = True
                continue
            key, sep, value = line.partition(":")
            value = value.strip()
            if key == "events":
                dump.events = tuple(value.split())
            elif key == "positions":
                n_pos = len(value.split())
            elif key == "totals":
                dump.totals = dict(zip(dump.events, map(int, value.split()), strict=False))
            elif key == "summary":
                summary = [int(x) for x in value.split()]
            elif key == "desc" and value.startswith("Trigger:"):
                dump.trigger = value.removeprefix("Trigger:").strip()
    if not dump.totals and summary:
        dump.totals = dict(zip(dump.events, summary, strict=False))
    return dump


def find_dump(files: Sequence[Path], request: str) -> CallgrindDump:
    """The dump among ``files`` made by the client request ``CALLGRIND_DUMP_STATS_AT(request)``."""
    for p in files:
        d = parse_callgrind(p)
        if d.trigger == f"Client Request: {request}":
            return d
    raise ProfileError(f"no callgrind dump {request!r} among {[str(p) for p in files]}")


# --------------------------------------------------------------------------------------
# the shim and the per-node wrappers (run inside the profiled process)


def valgrind_version() -> str | None:
    """``valgrind --version`` (e.g. ``valgrind-3.19.0``), or None if valgrind is absent."""
    exe = shutil.which("valgrind")
    if exe is None:
        return None
    r = subprocess.run([exe, "--version"], capture_output=True, text=True, check=False)
    return r.stdout.strip() or None


def build_shim(out_dir: Path) -> Path:
    """Write :data:`SHIM_SOURCE` to ``out_dir/hil_profile_shim.c`` and compile it into a shared
    library with ``$CC`` (default ``gcc``, else ``cc``); returns the library's path."""
    cc = os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")
    if not cc:
        raise ProfileError("no C compiler (gcc or cc, or $CC) to build the callgrind shim")
    out_dir.mkdir(parents=True, exist_ok=True)
    src = out_dir / "hil_profile_shim.c"
    lib = out_dir / "hil_profile_shim.so"
    src.write_text(SHIM_SOURCE)
    cmd = [cc, "-O1", "-fno-optimize-sibling-calls", "-shared", "-fPIC", "-o", str(lib), str(src)]
    r = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if r.returncode != 0:
        hint = " (is valgrind's header <valgrind/callgrind.h> installed?)"
        raise ProfileError(f"compiling the callgrind shim failed{hint}: {r.stderr.strip()}")
    return lib


class Shim:
    """The compiled shim, loaded with ctypes (``PyDLL``: the GIL stays held and a Python
    error set by a trampoline is raised on return)."""

    def __init__(self, path: Path) -> None:
        lib = ctypes.PyDLL(str(path))
        self.on_valgrind: Callable[[], int] = lib.hil_profile_on_valgrind
        self.start: Callable[[], None] = lib.hil_profile_start
        self.stop: Callable[[], None] = lib.hil_profile_stop
        lib.hil_profile_dump.argtypes = [ctypes.c_char_p]
        self._dump = lib.hil_profile_dump
        call = lib.hil_profile_call
        call.argtypes = [ctypes.c_int, ctypes.py_object, ctypes.py_object, ctypes.py_object]
        call.restype = ctypes.c_int
        #: ``call(slot, fn, args, out)``: ``out[0] = fn(*args)`` through trampoline ``slot``
        self.call: Callable[[int, Any, tuple[Any, ...], list[Any]], int] = call

    def dump(self, name: str) -> None:
        """Dump callgrind's counters since the last zero/dump under ``name``, and zero them."""
        self._dump(name.encode())


class _Noop:
    def tick(self, k: int) -> None:
        return None


def _settle_heap() -> None:
    """Collect, then freeze every object alive (:func:`gc.freeze`): the collections inside
    the counted ticks then scan only what the ticks allocated, not start-up's heap (whose
    size, and so when a full collection falls and into which node, depends on everything
    imported)."""
    gc.collect()
    gc.freeze()


class NodeAttribution:
    """The lockstep loop's ``tick_hook``: each wrapped callable gets its own trampoline.

    Instrumentation starts (counters zeroed) when the first wrapped node is called with tick
    ``warmup``; the counters are dumped as ``loop`` after the trace's ``add_rows`` of tick
    ``n_ticks - 1`` and instrumentation stops.
    """

    def __init__(self, shim: Shim, warmup: int, n_ticks: int) -> None:
        self.shim = shim
        self.warmup = warmup
        self.n_ticks = n_ticks
        self.slots: dict[str, int] = {}
        self.nodes: list[str] = []  # wrapped by the loop, in its order
        self.started = self.dumped = False

    def _slot(self, name: str) -> int:
        if name in self.slots:
            raise ProfileError(f"node {name!r} wrapped twice")
        if len(self.slots) >= N_SLOTS:
            raise ProfileError(f"more than {N_SLOTS} callables to attribute")
        self.slots[name] = len(self.slots)
        return self.slots[name]

    def _on(self) -> None:
        _settle_heap()
        self.shim.start()
        self.started = True

    def _off(self) -> None:
        self.shim.dump(LOOP_DUMP)
        self.shim.stop()
        self.dumped = True

    def wrap(
        self,
        slot: int,
        fn: Callable[..., Any],
        on_k: int = -1,
        off_k: int = -1,
    ) -> Callable[..., Any]:
        """``fn`` called through trampoline ``slot``; before the call with first argument
        ``on_k`` instrumentation starts, after the call with ``off_k`` the loop is dumped.
        Every wrapper has this one shape, so the calibration's cost is theirs."""
        call = self.shim.call
        out: list[Any] = [None]
        on, off = self._on, self._off

        def wrapped(*args: Any) -> Any:
            k = args[0]
            if k == on_k:
                on()
            call(slot, fn, args, out)
            if k == off_k:
                off()
            return out[0]

        return wrapped

    def __call__(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        first = not self.nodes
        self.nodes.append(name)
        slot = self._slot(name)
        return self.wrap(
            slot,
            fn,
            on_k=self.warmup if first else -1,
            off_k=self.n_ticks - 1 if name == "trace" else -1,
        )

    def calibrate(self, n_calls: int) -> None:
        """Dump ``calibration``: ``n_calls`` wrapped calls of a no-op tick (after as many
        uninstrumented ones, so that the interpreter has specialised the code)."""
        w = self.wrap(self._slot(CALIBRATION_DUMP), _Noop().tick)
        for k in range(n_calls):
            w(k)
        _settle_heap()
        self.shim.start()
        for k in range(n_calls):
            w(k)
        self.shim.dump(CALIBRATION_DUMP)
        self.shim.stop()


def numpy_cpu_features() -> list[str]:
    """The CPU features numpy detected in this process (its dispatch follows them)."""
    from numpy._core._multiarray_umath import __cpu_features__

    return sorted(k for k, v in __cpu_features__.items() if v)


def _child(spec: dict[str, Any]) -> None:
    """Inside valgrind: run one case with the per-node wrappers; writes ``spec["meta"]``."""
    from bus.clock import TickClock
    from hil.runtime import load_scenario

    shim = Shim(Path(spec["shim"]))
    if not shim.on_valgrind():
        raise ProfileError("the profiled child is not running under valgrind")
    warmup, ticks = int(spec["warmup"]), int(spec["ticks"])
    first = load_scenario(spec["config"])
    hz = float(first.rates.control_hz)
    duration = (warmup + ticks) / hz
    scenario = load_scenario(spec["config"], duration_s=duration)
    if TickClock(scenario.rates.control_hz).ticks_for(duration) != warmup + ticks:
        raise ProfileError(f"{warmup + ticks} ticks are not a whole duration at {hz} Hz")
    attribution = NodeAttribution(shim, warmup, warmup + ticks)
    attribution.calibrate(int(spec["calibration_calls"]))
    from hil.runtime.inprocess import run_inprocess

    rerun = spec.get("rerun", "none")
    out_dir = Path(spec["meta"]).parent / "recording" if rerun != "none" else None
    result = run_inprocess(scenario, tick_hook=attribution, rerun=rerun, out_dir=out_dir)
    if not (attribution.started and attribution.dumped):
        raise ProfileError("the loop never reached the measured ticks")
    meta = {
        "slots": {n: SLOT_FN.format(s) for n, s in attribution.slots.items()},
        "control_hz": hz,
        "trace_sha256": result.trace.sha256,
        "numpy_cpu_features": numpy_cpu_features(),
    }
    Path(spec["meta"]).write_text(json.dumps(meta))


# --------------------------------------------------------------------------------------
# the parent: run the cases under callgrind, reduce, report


def profile_case(
    name: str,
    config: str,
    warmup: int,
    ticks: int,
    out: Path,
    shim: Path,
    calibration_calls: int = CALIBRATION_CALLS,
) -> dict[str, Any]:
    """Run one case under callgrind (files in ``out/callgrind/``) and reduce it to
    instructions per tick (the ``CASE`` of the module docstring)."""
    vg = shutil.which("valgrind")
    if vg is None:
        raise ProfileError("valgrind is not installed (apt-get install valgrind)")
    cg_dir = out / "callgrind"
    cg_dir.mkdir(parents=True, exist_ok=True)
    base = cg_dir / f"{name}.callgrind"
    for old in cg_dir.glob(f"{name}.callgrind*"):
        old.unlink()
    log = cg_dir / f"{name}.valgrind.log"
    meta_path = cg_dir / f"{name}.meta.json"
    spec = {
        "config": str(REPO / config),
        "warmup": warmup,
        "ticks": ticks,
        "shim": str(shim),
        "meta": str(meta_path),
        "calibration_calls": calibration_calls,
        "rerun": "save" if name.endswith("_telemetry") else "none",
    }
    cmd = [
        vg,
        "--tool=callgrind",
        "--instr-atstart=no",
        f"--callgrind-out-file={base}",
        f"--log-file={log}",
        sys.executable,
        "-m",
        "hil.profile",
        json.dumps(spec),
    ]
    env = {**os.environ, "PYTHONHASHSEED": "0"}
    for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(k, "1")
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        tail = "\n".join((r.stderr or r.stdout).strip().splitlines()[-15:])
        raise ProfileError(f"profiling {name} under callgrind failed (see {log}):\n{tail}")
    meta = json.loads(meta_path.read_text())
    files = sorted(cg_dir.glob(f"{name}.callgrind*"))
    loop = find_dump(files, LOOP_DUMP)
    cal = find_dump(files, CALIBRATION_DUMP)
    slots: dict[str, str] = meta["slots"]
    cal_fn = slots.pop(CALIBRATION_DUMP)
    return {
        "config": config,
        "runtime": "inprocess",
        "rerun": spec["rerun"],
        "control_hz": meta["control_hz"],
        "warmup_ticks": warmup,
        "ticks": ticks,
        **reduce_dumps(loop, cal, slots, cal_fn, ticks, calibration_calls),
        "files": {"loop": str(loop.path), "calibration": str(cal.path), "valgrind_log": str(log)},
        "trace_sha256": meta["trace_sha256"],
        "numpy_cpu_features": meta["numpy_cpu_features"],
        "wall_s": wall,
    }


def reduce_dumps(
    loop: CallgrindDump,
    cal: CallgrindDump,
    slots: dict[str, str],
    cal_fn: str,
    ticks: int,
    calibration_calls: int,
) -> dict[str, Any]:
    """Instructions per tick from the ``loop`` and ``calibration`` dumps: per node (the
    inclusive cost of its trampoline ``slots[node]``), the total with the wrappers' own cost
    (measured on ``cal_fn``) taken out, and the loop's overhead between node calls."""
    for node, fn in slots.items():
        if loop.calls.get(fn) != ticks:
            raise ProfileError(
                f"{node}: {loop.calls.get(fn, 0)} calls of {fn} in the loop dump, not {ticks}"
            )
    if cal.calls.get(cal_fn) != calibration_calls:
        raise ProfileError(f"calibration: {cal.calls.get(cal_fn, 0)} calls of {cal_fn}")
    nodes = {node: loop.inclusive[fn] / ticks for node, fn in slots.items()}
    inner = cal.inclusive[cal_fn] / calibration_calls
    wrapper = cal.total / calibration_calls - inner
    total = (loop.total - wrapper * len(slots) * ticks) / ticks
    return {
        "instructions_per_tick": {
            "total": round(total, 1),
            "loop_overhead": round(total - sum(nodes.values()), 1),
            "nodes": {n: round(v, 1) for n, v in nodes.items()},
        },
        "raw": {
            "loop_instructions": loop.total,
            "wrapped_calls_per_tick": len(slots),
            "wrapper_overhead_per_call": round(wrapper, 1),
            "slot_call_overhead": round(inner, 1),
            "calibration_calls": calibration_calls,
            "slots": slots,
        },
    }


def run_profile(
    out: Path,
    cases: dict[str, tuple[str, int, int]] | None = None,
    calibration_calls: int = CALIBRATION_CALLS,
) -> dict[str, Any]:
    """Profile ``cases`` (default :data:`CASES`: name → scenario file, warm-up ticks,
    measured ticks), each in its own child process under callgrind, as many at once as
    there are CPUs; writes and returns ``out/profile.json`` (see the module docstring)."""

    version = valgrind_version()
    if version is None:
        raise ProfileError("valgrind is not installed (apt-get install valgrind)")
    out.mkdir(parents=True, exist_ok=True)
    shim = build_shim(out / "shim")
    summary: dict[str, Any] = {
        "tool": "callgrind",
        "valgrind": version,
        "event": "Ir",
        "cpu": cpu_model(),
        "unit": "instructions per control tick (mean over the measured ticks)",
        "cases": {},
    }
    cases = cases or CASES
    # one child per case, side by side (instruction counts do not depend on the load)
    workers = max(1, min(len(cases), os.cpu_count() or 1))
    with ThreadPoolExecutor(workers) as pool:
        futures = {
            name: pool.submit(profile_case, name, c, w, n, out, shim, calibration_calls)
            for name, (c, w, n) in cases.items()
        }
        summary["cases"] = {name: f.result() for name, f in futures.items()}
    (out / "profile.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def profile_table(summary: dict[str, Any]) -> Table:
    """Instructions per tick, per node and case (thousands), for the terminal."""
    cases = summary["cases"]
    t = Table(title="callgrind instructions per tick, thousands")
    t.add_column("node")
    for name, c in cases.items():
        t.add_column(f"{name} ({c['ticks']} ticks)", justify="right")
    names = {n for c in cases.values() for n in c["instructions_per_tick"]["nodes"]}
    order = {"plant": 0, "pc": 2, "trace": 3}  # boards/<bus> between plant and pc
    rows = sorted(names, key=lambda n: (order.get(n, 1), n))

    def cell(c: dict[str, Any], key: str) -> str:
        ipt = c["instructions_per_tick"]
        v = ipt["nodes"].get(key) if key in ipt["nodes"] else ipt.get(key)
        return "" if v is None else f"{v / 1e3:,.1f}"

    for key in [*rows, "loop_overhead", "total"]:
        t.add_row(key, *(cell(c, key) for c in cases.values()))
    return t


if __name__ == "__main__":
    _child(json.loads(sys.argv[1]))
