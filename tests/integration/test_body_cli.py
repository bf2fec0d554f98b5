"""The CLI on whole-body scenarios (``hil run``, ``hil scenarios``), its errors, and the push
experiment's search with tiny settings (structure and consistency, never a number)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from bus.errors import ConfigError
from hil.cli import app
from hil.config import CONFIG_DIR
from hil.experiments.push import DIRECTIONS, run_push
from hil.runtime import load_scenario

SCENARIOS = CONFIG_DIR / "scenarios"
runner = CliRunner()


def _flat(text: str) -> str:
    """CLI output without whitespace (rich wraps long lines)."""
    return re.sub(r"[\s│]+", "", text)


def test_run_whole_body_writes_metrics(tmp_path: Path) -> None:
    out = tmp_path / "run"
    r = runner.invoke(
        app, ["run", str(SCENARIOS / "stance.yaml"), "--duration", "0.2", "--out", str(out)]
    )
    assert r.exit_code == 0, r.output
    m = json.loads((out / "metrics.json").read_text())
    for k in ("fell", "fell_at_s", "com_rms_error_m", "torso_rms_error_rad", "max_foot_slip_m",
              "estimators", "wbc_solve_ms", "estimator_ms", "qp_failures", "trace_sha256",
              "within_bounds", "passed", "sim_time_s", "wall_time_s", "rtf"):  # fmt: skip
        assert k in m, k
    assert m["sim_time_s"] == pytest.approx(0.2) and m["ticks"] == 200
    assert m["rtf"] > 0 and m["fell"] is False
    assert set(m["estimators"]) == {"in_loop", "staged", "kinematic"}
    assert set(m["within_bounds"]) == {"com_rms_error_m", "torso_rms_error_rad", "max_foot_slip_m"}
    assert "passed" in r.output and "trace_sha256" in r.output


def _copy(tmp_path: Path, replace: tuple[str, str] = ("", ""), name: str = "bad_stance") -> Path:
    """stance.yaml in tmp_path, extending the shipped defaults with absolute robot files."""
    defaults = load_scenario(SCENARIOS / "stance.yaml").files
    text = (SCENARIOS / "stance.yaml").read_text().replace(*replace)
    text = text.replace("extends: defaults.yaml", f"extends: {SCENARIOS / 'defaults.yaml'}")
    text += f"files: {json.dumps(defaults.model_dump())}\n"
    f = tmp_path / f"{name}.yaml"
    f.write_text(text)
    return f


def test_bad_whole_body_file_names_file_and_field(tmp_path: Path) -> None:
    f = _copy(tmp_path, ("com_rms_error_m: 0.01", "com_rms_error_m: -0.01"))
    with pytest.raises(ConfigError) as e:
        load_scenario(f)
    assert str(f) in str(e.value) and "bounds.com_rms_error_m" in str(e.value)
    r = runner.invoke(app, ["run", str(f), "--duration", "0.1", "--out", str(tmp_path / "o")])
    assert r.exit_code == 2
    flat = _flat(r.output)
    assert _flat(str(f)) in flat and "bounds.com_rms_error_m" in flat
    assert not (tmp_path / "o" / "metrics.json").exists()
    g = _copy(tmp_path, ("name: stance", "pc: {controller: walking}\nname: stance"))
    with pytest.raises(ConfigError, match=r"(?s)bad_stance\.yaml: .*pc: Input tag 'walking'"):
        load_scenario(g)
    h = _copy(tmp_path, ("bounds: {", "other: {"))
    with pytest.raises(ConfigError, match=r"(?s)bad_stance\.yaml: .*other: Extra inputs"):
        load_scenario(h)


def test_scenarios_sweep_in_parallel(tmp_path: Path) -> None:
    folder = tmp_path / "scenarios"
    folder.mkdir()
    _copy(folder, name="one")
    _copy(folder, ("name: stance", "name: two"), name="two")
    _copy(folder, ("com_rms_error_m: 0.01", "com_rms_error_m: zero"), name="broken")
    (folder / "defaults.yaml").write_text("not: a scenario\n")  # skipped by name
    out = tmp_path / "sweep"
    args = ["scenarios", "--dir", str(folder), "--duration", "0.15", "--jobs", "2"]
    r = runner.invoke(app, [*args, "--out", str(out)])
    assert r.exit_code == 1, r.output  # one scenario errored: the sweep says so
    assert "1/3 scenario(s) errored" in r.output and "broken" in r.output
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == {"one", "two", "broken"}
    assert "bounds.com_rms_error_m" in summary["broken"]["error"]
    assert summary["broken"]["passed"] is False
    for name in ("one", "two"):
        row = summary[name]
        assert "error" not in row, row
        assert (out / name / "metrics.json").is_file()
        assert row["fell"] is False and isinstance(row["passed"], bool)
        assert set(row["estimators"]) == {"in_loop", "staged", "kinematic"}
        assert row["passed"] == all(b["ok"] for b in row["within_bounds"].values())
    assert summary["one"]["trace_sha256"] == summary["two"]["trace_sha256"]  # same robot
    r = runner.invoke(app, ["scenarios", "--dir", str(folder), "--only", "nope"])
    assert r.exit_code == 2 and "nope" in r.output


@pytest.mark.slow
def test_push_search_is_consistent(tmp_path: Path) -> None:
    # tiny: 0.5 s runs, two trials per direction from 60 N·s (which falls within 0.35 s),
    # no unpushed run (test_real_stance_run stands)
    s = run_push(
        tmp_path,
        quick=True,
        push_at_s=0.05,
        after_s=0.35,
        steps=2,
        first_n_s=60.0,
        baseline=False,
    )
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk == json.loads(json.dumps(s))
    assert on_disk["baseline"] is None and on_disk["settings"]["duration_s"] == 0.5
    for d in DIRECTIONS:
        value = on_disk[d]
        trials = on_disk["trials"][d]
        lo, hi = on_disk["bracket"][d]
        assert len(trials) == 2 and trials[0]["impulse_n_s"] == 60.0
        for t in trials:
            assert isinstance(t["survived"], bool) and "error" not in t, t
            assert t["force_n"] == pytest.approx(t["impulse_n_s"] / 0.1)
        survived = [t["impulse_n_s"] for t in trials if t["survived"]]
        fell = [t["impulse_n_s"] for t in trials if not t["survived"]]
        assert lo == value
        # the reported value is a survived trial (or the unpushed run), the bracket monotone
        assert value == (max(survived) if survived else 0.0)
        if fell:
            assert hi == min(fell) and value < hi
            assert all(x < hi for x in survived) and all(x > value for x in fell)
            above = sorted(t for t in (t["impulse_n_s"] for t in trials) if t > value)
            assert above and above[0] == hi  # the next-higher impulse tried fell
            assert not next(t for t in trials if t["impulse_n_s"] == hi)["survived"]
        else:
            assert hi is None and any("bracket is open" in n for n in on_disk["notes"])
        for t in trials:
            if not t["survived"]:
                assert t["fell_at_s"] is not None and math.isfinite(t["fell_at_s"])
