"""The hand: phases switch it on and off; it holds where it closed or at a given angle."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from bus.errors import ConfigError
from plant import Hand, HandConfig, HandPhase, Plant

MS = 1_000_000


def test_hand_switches_with_its_phases_and_captures_where_it_closes() -> None:
    hand = Hand(
        [
            HandPhase(start_s=0.1, end_s=0.2, stiffness_nm_rad=40.0, damping_nm_s_rad=2.0),
            HandPhase(start_s=0.3, end_s=0.4, stiffness_nm_rad=10.0, hold_position_rad=0.5),
        ]
    )
    assert hand.torque(50 * MS, 1.0, 0.0) == 0.0 and not hand.active
    # closes at 0.1 s where the link is (0.25 rad): no torque at that instant but damping
    assert hand.torque(100 * MS, 0.25, 0.5) == pytest.approx(-2.0 * 0.5)
    assert hand.active and hand.hold_position_rad == 0.25
    # keeps holding 0.25 rad as the link moves
    assert hand.torque(150 * MS, 0.35, 0.0) == pytest.approx(-40.0 * 0.1)
    assert hand.hold_position_rad == 0.25
    # end time is exclusive
    assert hand.torque(200 * MS, 0.35, 0.0) == 0.0 and not hand.active
    assert hand.hold_position_rad is None
    # second phase holds its given angle, with its own gains
    assert hand.torque(300 * MS, 0.0, 0.0) == pytest.approx(-10.0 * (0.0 - 0.5))
    assert hand.hold_position_rad == 0.5
    assert hand.torque(450 * MS, 0.0, 0.0) == 0.0 and not hand.active


def test_hand_reset_forgets_the_held_position() -> None:
    hand = Hand([HandPhase(start_s=0.0, end_s=1.0)])
    hand.torque(0, 0.3, 0.0)
    hand.reset()
    assert not hand.active
    hand.torque(0, -0.2, 0.0)
    assert hand.hold_position_rad == -0.2


def test_phases_must_be_ordered_and_not_overlap() -> None:
    with pytest.raises(ValidationError, match="end_s"):
        HandPhase(start_s=1.0, end_s=1.0)
    with pytest.raises(ValidationError, match="overlap"):
        HandConfig(
            joint="j", phases=(HandPhase(start_s=0.0, end_s=1.0), HandPhase(start_s=0.5, end_s=2.0))
        )
    HandConfig(
        joint="j", phases=(HandPhase(start_s=0.0, end_s=1.0), HandPhase(start_s=1.0, end_s=2.0))
    )


def test_hand_holds_the_link_in_the_plant_then_lets_go(run, cfg) -> None:
    # the motor pushes with k_t N v/R = 4 N·m from 0.2 s; the hand (40 N·m/rad) closes at 0.2 s
    # and holds until 3.2 s, long enough for the back-EMF-damped motor to settle against it
    phase = {"start_s": 0.2, "end_s": 3.2, "stiffness_nm_rad": 40.0, "damping_nm_s_rad": 4.0}
    # (the voltages sent with step(t) drive the interval ending at t: "s > 0.2" starts at 0.2 s)
    out = run(cfg(rig={"hand": (phase,)}), 3.6, lambda s: 2.0 if s > 0.2 else 0.0)
    by_ms = {o.truth.t_ns // MS: o.truth for o in out}
    hold = by_ms[200].link_position_rad[0]
    assert hold == 0.0  # nothing moved before the push: the hand closes where the link is
    assert not by_ms[199].hand_force_active and by_ms[200].hand_force_active
    assert by_ms[3199].hand_force_active and not by_ms[3200].hand_force_active
    held = by_ms[3190]
    # in equilibrium the hand takes the spring torque: deflection τ_s/k_h from the held angle
    tau = held.spring_torque_nm[0]
    assert 4.0 - 0.8 - 1e-3 <= tau <= 4.0  # the motor's torque less (at most) its friction
    assert held.link_position_rad[0] - hold == pytest.approx(tau / 40.0, rel=1e-3)
    assert abs(held.link_velocity_rad_s[0]) < 1e-4
    # let go: the link runs away towards the no-load speed (4 - 0.8)/8.51 rad/s
    assert by_ms[3600].link_velocity_rad_s[0] > 0.3


def test_hand_active_is_in_the_signals(run, cfg) -> None:
    config = cfg(rig={"hand": ({"start_s": 0.0, "end_s": 0.005},)})
    plant = Plant(config)
    run(plant, 0.002)
    assert plant.signals()["plant/joint/hand_active"] == 1.0
    plant = Plant(config)
    run(plant, 0.01)
    assert plant.signals()["plant/joint/hand_active"] == 0.0


def test_a_hand_too_stiff_for_the_physics_rate_is_refused(cfg) -> None:
    stiff = {"start_s": 0.0, "end_s": 1.0, "stiffness_nm_rad": 1e6}
    with pytest.raises(ConfigError, match=r"joint joint: spring 200\.0 N·m/rad and the hand's"):
        Plant(cfg(rig={"hand": (stiff,)}))
    Plant(cfg(rig={"hand": (stiff,), "clamped": True}))  # a locked link: the hand cannot move it
    Plant(cfg(rig={"hand": ({**stiff, "stiffness_nm_rad": 1e4},)}))


def test_the_hand_must_hold_a_joint_of_the_robot(cfg) -> None:
    config = cfg().model_copy(update={"hand": HandConfig(joint="elbow")})
    with pytest.raises(ConfigError, match=r"plant\.hand\.joint: 'elbow' is not a joint"):
        Plant(config)
