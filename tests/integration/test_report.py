"""``hil report --quick`` end to end (the session's one run, ``quick_report`` in conftest):
every section and every row present, values in physical ranges, the report's numbers those of
the runs it made, and figures and HTML that a reader can open."""

from __future__ import annotations

import json
import re
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import pytest

from hil.experiments.report import PUSH_DIRECTIONS, PUSH_FRACTIONS, QUICK_JOINTS, scenario_files

SECTIONS = ("fig4a", "fig4bc", "fig4d", "fig4e", "fig4f", "fig5", "fig6", "identification",
            "timings")  # fmt: skip


@pytest.fixture(scope="module")
def report(quick_report: Path) -> dict[str, Any]:
    return json.loads((quick_report / "report.json").read_text())


def _section(report: dict[str, Any], key: str) -> dict[str, Any]:
    return next(s for s in report["sections"] if s["key"] == key)


def test_every_section_states_claim_measurement_and_verdict(report: dict[str, Any]) -> None:
    assert [s["key"] for s in report["sections"]] == list(SECTIONS)
    for s in report["sections"]:
        assert s["claim"] and s["measured"] and s["rule"]
        assert isinstance(s["agree"], bool)
        assert "n/a" not in s["measured"], (s["key"], s["measured"])


def test_figures_are_pictures(quick_report: Path, report: dict[str, Any]) -> None:
    figures = [f for s in report["sections"] for f in s["figures"]]
    assert {"fig4a/bode.png", "fig4bc/holding.png", "fig4d.png", "fig4e.png", "fig4f.png",
            "fig5.png"} <= set(figures)  # fmt: skip
    for f in figures:
        data = (quick_report / f).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000, f


class _Html(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.tags: dict[str, int] = {}
        self.images: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags[tag] = self.tags.get(tag, 0) + 1
        if tag == "img":
            self.images.append(dict(attrs)["src"] or "")


def test_html_renders_the_markdown(quick_report: Path, report: dict[str, Any]) -> None:
    md = (quick_report / "report.md").read_text()
    page = _Html()
    page.feed((quick_report / "report.html").read_text())
    # one h2 per section, the summary table and the three tables (Fig. 5, 6, identification)
    assert page.tags["h2"] == len(SECTIONS) == md.count("\n## ")
    assert page.tags["table"] == 4
    assert sorted(page.images) == sorted(re.findall(r"!\[[^]]*\]\(([^)]+)\)", md))
    for src in page.images:
        assert (quick_report / src).is_file()


def test_fig6_has_every_scenario_with_its_measured_figures(
    quick_report: Path, report: dict[str, Any]
) -> None:
    s = _section(report, "fig6")
    names = [p.stem for p in scenario_files()]
    assert sorted(s["numbers"]) == sorted(names)
    rows = s["table"].splitlines()[2:]
    assert [r.split("|")[1].strip() for r in rows] == names
    # the numbers are the runs' own: each row's CoM RMS is the one its cached record holds
    records = [json.loads(p.read_text()) for p in (quick_report / "cache").glob("*.json")]
    by_name = {r["metrics"]["scenario"]: r["metrics"] for r in records}
    for name, row in zip(names, rows, strict=True):
        com = float(row.split("|")[4].split("/")[0])
        assert com == pytest.approx(by_name[name]["com_rms_error_m"], rel=2e-3)
        assert 0.0 < com < 0.05


def test_fig5_conditions_cover_the_pushes_and_the_rotation(report: dict[str, Any]) -> None:
    s = _section(report, "fig5")
    rows = s["numbers"]["conditions"]
    assert rows[0]["condition"] == "yaw_1hz"
    pushes = [r for r in rows if r["condition"].startswith("push_")]
    assert len(pushes) == len(PUSH_DIRECTIONS) * len(PUSH_FRACTIONS)
    for r in rows:
        assert 0.0 <= r["max_tilt_deg"] < 90.0
        assert 0.0 <= r["cop_reach_max"] <= 1.01  # soft pads: the CoP a hair past the outline
        for est in ("staged", "kinematic"):
            assert 0.0 < r["com_height_rms_m"][est] < 0.2
        assert r["rolled"] == (r["max_tilt_deg"] >= 1.0)
    # the impulses are the push search's: the largest is the survived end of each bracket
    for d in PUSH_DIRECTIONS:
        ours = [r["impulse_n_s"] for r in pushes if r["condition"].startswith(f"push_{d}_")]
        assert max(ours) == pytest.approx(report["push"][d])
        assert sorted(ours) == ours


def test_fig4f_variants_change_the_run(quick_report: Path, report: dict[str, Any]) -> None:
    n = _section(report, "fig4f")["numbers"]
    assert set(n) == {"staged in the loop", "kinematic in the loop", "staged + joint damping"}
    torso = [v["torso_rms_error_rad"] for v in n.values()]
    assert len(set(torso)) == 3 and all(0.0 < x < 0.2 for x in torso)
    assert not any(v["fell"] for v in n.values())


def test_bode_and_timings_are_physical(report: dict[str, Any]) -> None:
    b = _section(report, "fig4a")["numbers"]
    for k in ("pi_onboard", "ff_onboard", "ffp_onboard", "ffp_pc_15ms"):
        assert 0.1 <= b[k]["bandwidth_hz"] <= 60.0
        assert -50.0 < b[k]["phase_lag_ms_at_1hz"] < 50.0
    t = _section(report, "timings")["numbers"]  # wall-clock medians: present, not bounded here
    assert all(isinstance(v, float) and v > 0.0 for v in t.values())


def test_identification_of_the_quick_joints(quick_report: Path, report: dict[str, Any]) -> None:
    s = _section(report, "identification")
    assert s["numbers"]["joints"] == list(QUICK_JOINTS)
    ident = json.loads((quick_report / "identification" / "identification.json").read_text())
    assert s["numbers"]["max_rel_error"] == ident["max_rel_error"] < 0.05
    assert len(s["table"].splitlines()) >= len(QUICK_JOINTS) + 2
