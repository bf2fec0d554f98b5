"""``hil profile``: per-node callgrind instruction counts, and the callgrind output parser.

Both tests run real valgrind (skipped, saying so, where it is not installed); together they
take well under a minute (mostly the profiled child's start-up under valgrind).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from hil.config import load_scenario
from hil.profile import REPO, build_shim, parse_callgrind, run_profile

needs_valgrind = pytest.mark.skipif(
    shutil.which("valgrind") is None, reason="valgrind is not installed (apt-get install valgrind)"
)
SINGLE_JOINT = "configs/single_joint.yaml"


@needs_valgrind
def test_single_joint_profile_under_callgrind(tmp_path: Path) -> None:
    warmup, ticks = 20, 60
    summary = run_profile(
        tmp_path, cases={"single_joint": (SINGLE_JOINT, warmup, ticks)}, calibration_calls=500
    )
    assert json.loads((tmp_path / "profile.json").read_text()) == summary
    assert summary["tool"] == "callgrind" and summary["event"] == "Ir"
    assert summary["valgrind"].startswith("valgrind-")
    assert isinstance(summary["cpu"], str) and summary["cpu"]
    assert set(summary["cases"]) == {"single_joint"}

    case = summary["cases"]["single_joint"]
    assert case["config"] == SINGLE_JOINT and case["runtime"] == "inprocess"
    assert (case["warmup_ticks"], case["ticks"], case["control_hz"]) == (warmup, ticks, 1000.0)
    scenario = load_scenario(REPO / SINGLE_JOINT)
    ipt = case["instructions_per_tick"]
    (bus,) = scenario.bus_configs()
    assert list(ipt["nodes"]) == ["plant", f"boards/{bus}", "pc", "trace"]
    assert all(v > 0 for v in ipt["nodes"].values()), ipt
    # the nodes account for the tick: what is left is the loop's own bookkeeping
    total, nodes = ipt["total"], sum(ipt["nodes"].values())
    assert ipt["loop_overhead"] == pytest.approx(total - nodes, abs=1.0)
    assert -0.001 * total <= total - nodes <= 0.05 * total, ipt

    raw = case["raw"]
    assert raw["wrapped_calls_per_tick"] == 4 and raw["calibration_calls"] == 500
    assert raw["wrapper_overhead_per_call"] > 0 and raw["slot_call_overhead"] > 0
    assert set(raw["slots"]) == set(ipt["nodes"])
    loop = parse_callgrind(Path(case["files"]["loop"]))
    assert loop.trigger == "Client Request: loop"
    assert loop.total == raw["loop_instructions"]
    for node, fn in raw["slots"].items():
        assert loop.calls[fn] == ticks
        assert loop.inclusive[fn] / ticks == pytest.approx(ipt["nodes"][node], abs=0.1)
    expected = total * ticks + raw["wrapper_overhead_per_call"] * 4 * ticks
    assert loop.total == pytest.approx(expected, rel=1e-6)
    assert Path(case["files"]["valgrind_log"]).exists()

    # the wrappers change nothing the nodes do: same trace as an unprofiled run on numpy's
    # kernels for the CPU valgrind emulates (no AVX-512: the dispatch targets it lacks off)
    assert (
        plain_trace_sha256((warmup + ticks) / 1e3, case["numpy_cpu_features"])
        == (case["trace_sha256"])
    )


def plain_trace_sha256(duration_s: float, cpu_features: list[str]) -> str:
    """``trace_sha256`` of the single joint run in a child whose numpy dispatches only to
    targets within ``cpu_features``."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    off = [t for t in __cpu_dispatch__ if __cpu_features__.get(t) and t not in cpu_features]
    code = (
        "from hil.config import load_scenario; from hil.runtime.inprocess import run_inprocess; "
        f"print(run_inprocess(load_scenario({str(REPO / SINGLE_JOINT)!r}, "
        f"duration_s={duration_s!r})).trace.sha256)"
    )
    env = {**os.environ, "NPY_DISABLE_CPU_FEATURES": " ".join(off)}
    r = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    )
    return r.stdout.strip().splitlines()[-1]


DEMO_C = r"""
#include <valgrind/callgrind.h>
volatile long sink;
__attribute__((noinline)) static void leaf(long i) { sink += i * 3; }
__attribute__((noinline)) static void mid(long n) { for (long i = 0; i < n; i++) leaf(i); }
int main(void) {
    CALLGRIND_ZERO_STATS;
    for (int j = 0; j < 10; j++) mid(100);
    CALLGRIND_DUMP_STATS_AT("demo");
    return 0;
}
"""


@needs_valgrind
@pytest.mark.parametrize(
    "options",
    [[], ["--compress-strings=no", "--compress-pos=no", "--dump-instr=yes"]],
    ids=["default", "uncompressed-instr"],
)
def test_parse_real_callgrind_output(tmp_path: Path, options: list[str]) -> None:
    build_shim(tmp_path / "shim")  # the same compiler check the profiler makes
    src = tmp_path / "demo.c"
    src.write_text(DEMO_C)
    exe = tmp_path / "demo"
    cc = shutil.which("gcc") or shutil.which("cc")
    assert cc is not None
    flags = ["-O1", "-fno-inline", "-fno-optimize-sibling-calls", "-g"]
    subprocess.run([cc, *flags, "-o", str(exe), str(src)], check=True)
    out = tmp_path / "cg.out"
    subprocess.run(
        ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", *options, str(exe)],
        check=True,
        capture_output=True,
    )
    dumps = {d.trigger: d for d in map(parse_callgrind, sorted(tmp_path.glob("cg.out*")))}
    demo = dumps["Client Request: demo"]
    assert demo.events[0] == "Ir" and demo.total == demo.totals["Ir"] > 0
    assert sum(demo.exclusive.values()) == demo.total  # every cost line read exactly once
    assert demo.calls["mid"] == 10 and demo.calls["leaf"] == 1000
    assert demo.inclusive["mid"] == demo.exclusive["mid"] + demo.inclusive["leaf"]
    assert demo.inclusive["leaf"] == demo.exclusive["leaf"] > 1000  # a few instructions a call
    assert demo.total > demo.inclusive["mid"]
    assert "Program termination" in dumps
