"""The whole robot with its torque loops on the PC (``pc.torque_loop: pc``), 7.5 ms one way:
the boards apply the PC's voltages (VOLTAGE mode, no fault), the robot stands; the same run
with the loops on the boards sends TORQUE commands."""

from __future__ import annotations

import pytest

from bus.messages import BoardState, Mode
from hil.config import CONFIG_DIR, load_scenario
from hil.experiments.common import deep_update
from hil.runtime import run_scenario, scenario_metrics

STANCE = CONFIG_DIR / "scenarios" / "stance.yaml"
PC_LAW = {"law": "ffp", "kp_v_per_nm": 0.05, "coulomb_factor": 1.0}


@pytest.mark.parametrize("loop", ["pc", "onboard"])
def test_the_torque_loops_run_where_the_config_says(loop: str) -> None:
    base = load_scenario(STANCE, duration_s=0.6)
    change = {"pc_link.latency_ns": 7_500_000, "pc.torque_loop": loop}
    if loop == "pc":
        change["pc.pc_torque_law"] = PC_LAW
    s = deep_update(base, change)
    if loop == "pc":
        law = s.pc_config().pc_torque_laws[0]
        assert law.kp_v_per_nm == 0.05 and law.model == s.motor_model(s.joint_order[0])
    r = run_scenario(s)
    m = scenario_metrics(r, s)
    assert m["fell"] is False and m["faults_raised"] == {}, m["faults_raised"]
    tr = r.trace
    arms = set(s.whole_body_pc.position_joints)
    torque_mode = Mode.VOLTAGE if loop == "pc" else Mode.TORQUE
    for j in s.joint_order:
        assert tr.last(f"board/{j}/state") == BoardState.ENABLED, j
        assert tr.last(f"board/{j}/mode") == (Mode.POSITION if j in arms else torque_mode), j
    # stale only before each board's first STATUS came back (~9 ticks), not every tick: the
    # limit follows the 7.5 ms link
    assert tr.last("pc/stale_ticks") <= len(s.joint_order) * 12
