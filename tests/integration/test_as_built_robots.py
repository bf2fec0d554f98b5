"""The must-holds of the as-built robot: other robots (as-built seeds 2 and 3; seed 1 is the
shipped default every other test runs) stay up in every scenario within its bounds, and
stand 6 N·s pushes front, back and side. The 10 s figures for all three seeds come from
``hil scenarios --duration 10 --as-built 1 --as-built 2 --as-built 3`` (README); here 3 s."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest
from typer.testing import CliRunner

from hil.cli import app
from hil.experiments.common import parallel_map
from hil.experiments.push import DIRECTIONS, QUICK, trial

runner = CliRunner()
SEEDS = (2, 3)


@pytest.mark.slow
def test_other_robots_stay_up_in_every_scenario_within_bounds(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    args = ["scenarios", "--out", str(out), "--duration", "3", "--jobs", "2"]
    r = runner.invoke(app, [*args, *(x for s in SEEDS for x in ("--as-built", str(s)))])
    assert r.exit_code == 0, r.output
    summary = json.loads((out / "summary.json").read_text())
    scenarios = {n.split("@")[0] for n in summary}
    assert len(summary) == len(scenarios) * len(SEEDS) and len(scenarios) >= 12
    for name, row in summary.items():
        assert row["fell"] is False and row["passed"] is True, (name, row)
        assert row["qp_failures"] == 0, (name, row)
    # different robots: each seed's trace differs from the other's
    for sc in scenarios:
        assert summary[f"{sc}@2"]["trace_sha256"] != summary[f"{sc}@3"]["trace_sha256"]


@pytest.mark.slow
def test_every_robot_survives_six_newton_seconds_each_way() -> None:
    jobs = [(replace(QUICK, as_built=seed), d, 6.0) for seed in (1, *SEEDS) for d in DIRECTIONS]
    records = parallel_map(trial, jobs, workers=2)
    for (s, d, _), rec in zip(jobs, records, strict=True):
        assert "error" not in rec, rec
        assert rec["survived"] is True, (s.as_built, d, rec)
    assert len({rec["trace_sha256"] for rec in records}) == len(records)
