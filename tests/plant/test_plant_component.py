"""The plant as a component, on the test rig: time semantics, inputs, determinism, signals."""

from __future__ import annotations

import math

import pytest

from bus.errors import ConfigError, HilError
from bus.messages import MotorVoltages, PlantInputs, PlantOutputs, Push
from plant import JOINT_SIGNALS, Plant, PlantInputError
from plant.signals import BASIC_JOINT_SIGNALS

MS = 1_000_000


def volts(*v: float, t_ns: int = 0) -> PlantInputs:
    return PlantInputs(MotorVoltages(t_ns, 0, tuple(v)))


def test_first_step_integrates_nothing_and_returns_the_initial_readings(cfg) -> None:
    plant = Plant(cfg(initial_position_rad=0.3))
    out = plant.step(0, volts(10.0))
    t = out.truth
    assert t.t_ns == 0 and out.sensors.t_ns == 0 and out.sensors.seq == 0
    assert t.motor_position_rad == (0.3,) and t.link_position_rad == (0.3,)
    assert t.motor_current_a == (0.0,) and t.applied_voltage_v == (0.0,)
    assert out.sensors.link_position_rad[0] == pytest.approx(0.3, abs=2 * math.pi / 4096)
    # the voltage received at t = 0 drives [0, 1 ms]
    out = plant.step(MS, PlantInputs())
    assert out.truth.applied_voltage_v == (10.0,) and out.truth.motor_current_a[0] > 0.0
    assert out.sensors.seq == 1 and out.truth.t_ns == MS


def test_step_brings_the_plant_to_t_with_the_physics_substeps(cfg) -> None:
    plant = Plant(cfg(tick_hz=500.0, physics_hz=2000.0))
    assert plant.tick_period_ns == 2 * MS and plant.substeps_per_tick == 4
    plant.step(0, volts(6.0))
    ref = Plant(cfg(tick_hz=2000.0, physics_hz=2000.0))
    ref.step(0, volts(6.0))
    for k in range(1, 5):
        last = ref.step(k * MS // 2, PlantInputs())
    # one 2 ms tick of 4 substeps = four 0.5 ms ticks of one substep, bit for bit
    assert plant.step(2 * MS, PlantInputs()).truth == last.truth


def test_voltages_are_held_until_the_next_message(cfg) -> None:
    plant = Plant(cfg())
    plant.step(0, volts(3.0))
    for k in range(1, 4):
        assert plant.step(k * MS, PlantInputs()).truth.applied_voltage_v == (3.0,)
    assert plant.step(4 * MS, volts(-2.0)).truth.applied_voltage_v == (-2.0,)
    assert plant.step(5 * MS, PlantInputs()).truth.applied_voltage_v == (-2.0,)


def test_no_voltage_ever_means_zero_volts(cfg) -> None:
    plant = Plant(cfg())
    for k in range(3):
        out = plant.step(k * MS, PlantInputs())
    assert out.truth.applied_voltage_v == (0.0,) and out.truth.motor_current_a == (0.0,)


@pytest.mark.parametrize("bad_t", [2 * MS + 1, 3 * MS, MS, 0, -MS])
def test_a_step_that_is_not_the_next_tick_is_refused(cfg, bad_t: int) -> None:
    plant = Plant(cfg())
    plant.step(0, PlantInputs())
    plant.step(MS, PlantInputs())
    with pytest.raises(PlantInputError, match="expected t_ns=2000000"):
        plant.step(bad_t, PlantInputs())
    assert plant.step(2 * MS, PlantInputs()).truth.t_ns == 2 * MS  # still usable


def test_first_step_must_be_at_zero(cfg) -> None:
    with pytest.raises(PlantInputError, match="expected t_ns=0"):
        Plant(cfg()).step(MS, PlantInputs())


def test_using_the_plant_before_reset_is_a_clear_error() -> None:
    plant = Plant()
    with pytest.raises(PlantInputError, match="reset"):
        plant.step(0, PlantInputs())


@pytest.mark.parametrize("voltages", [(), (1.0, 2.0)])
def test_wrong_number_of_voltages_raises_a_clear_error(cfg, voltages) -> None:
    plant = Plant(cfg())
    with pytest.raises(PlantInputError, match=r"carries \d voltages, expected 1") as err:
        plant.step(0, PlantInputs(MotorVoltages(0, 0, voltages)))
    assert isinstance(err.value, ValueError) and isinstance(err.value, HilError)


def test_nan_voltage_is_applied_as_zero_and_counted(cfg) -> None:
    def drive(first: float) -> tuple[list[PlantOutputs], Plant]:
        plant = Plant(cfg())
        outs = [plant.step(0, volts(5.0))]
        outs.append(plant.step(MS, volts(first)))
        outs += [plant.step(k * MS, PlantInputs()) for k in range(2, 6)]
        return outs, plant

    with_nan, plant = drive(math.nan)
    with_zero, reference = drive(0.0)
    assert [o.truth for o in with_nan] == [o.truth for o in with_zero]
    assert plant.nan_voltage_counts.tolist() == [1.0] and reference.nan_voltage_counts[0] == 0
    assert plant.signals()["plant/joint/nan_voltage_count"] == 1.0
    assert plant.signals()["plant/nan_voltage_count"] == 1.0
    plant.step(6 * MS, volts(math.nan))
    plant.step(7 * MS, volts(math.nan))
    assert plant.signals()["plant/joint/nan_voltage_count"] == 3.0
    assert plant.signals()["plant/joint/voltage_v"] == 0.0


def profile(s: float) -> float:
    return 6.0 * math.sin(2 * math.pi * 3.0 * s) + (1.0 if s > 0.1 else 0.0)


def test_same_config_and_seed_give_bit_identical_outputs(run, cfg) -> None:
    config = cfg(seed=11, rig={"hand": ({"start_s": 0.05, "end_s": 0.15},)})
    a, b = Plant(config), Plant(config)
    out_a, out_b = run(a, 0.3, profile), run(b, 0.3, profile)
    assert [o.sensors for o in out_a] == [o.sensors for o in out_b]
    assert [o.truth for o in out_a] == [o.truth for o in out_b]
    assert list(a.signals().items()) == list(b.signals().items())
    # and a reset replays the run exactly
    a.reset(config)
    assert [o.sensors for o in run(a, 0.3, profile)] == [o.sensors for o in out_b]


def test_another_seed_changes_only_the_sensor_noise(run, cfg) -> None:
    out_a = run(Plant(cfg(seed=1)), 0.1, profile)
    out_b = run(Plant(cfg(seed=2)), 0.1, profile)
    assert [o.truth for o in out_a] == [o.truth for o in out_b]
    assert [o.sensors.torque_nm for o in out_a] != [o.sensors.torque_nm for o in out_b]


def test_signals_are_named_per_joint_in_a_fixed_order(run, cfg) -> None:
    plant = Plant(cfg(joint_names=("elbow",)))
    out = run(plant, 0.05, 4.0)[-1]
    sig = plant.signals()
    assert list(sig) == [f"plant/elbow/{name}" for name in JOINT_SIGNALS] + [
        "plant/push_active",
        "plant/nan_voltage_count",
    ]
    assert tuple(sig) == plant.signal_names and tuple(sig.values()) == plant.signal_values()
    assert all(isinstance(v, float) for v in sig.values())
    t, s = out.truth, out.sensors
    assert sig["plant/elbow/motor_position_rad"] == t.motor_position_rad[0]
    assert sig["plant/elbow/spring_torque_nm"] == t.spring_torque_nm[0]
    assert sig["plant/elbow/current_a"] == t.motor_current_a[0]
    assert sig["plant/elbow/friction_nm"] == t.friction_torque_nm[0]
    assert sig["plant/elbow/voltage_v"] == 4.0
    assert sig["plant/elbow/measured_torque_nm"] == s.torque_nm[0]
    assert sig["plant/elbow/measured_link_position_rad"] == s.link_position_rad[0]
    assert sig["plant/elbow/measured_motor_position_rad"] == s.motor_position_rad[0]
    assert sig["plant/elbow/measured_current_a"] == s.motor_current_a[0]
    assert sig["plant/elbow/motor_torque_nm"] == 0.04 * 100 * t.motor_current_a[0]
    assert out.imu is None and out.ft == ()  # the rig has neither


def test_without_detail_or_hand_the_rig_traces_the_basic_joint_signals(cfg) -> None:
    config = cfg().model_copy(update={"detailed_signals": False, "hand": None})
    plant = Plant(config)
    plant.step(0, volts(1.0))
    assert list(plant.signals()) == [f"plant/joint/{s}" for s in BASIC_JOINT_SIGNALS] + [
        "plant/push_active",
        "plant/nan_voltage_count",
    ]


def test_a_push_on_the_link_turns_it(run, cfg) -> None:
    """Pushes work on any robot: 2 N for 10 ms along the world's x at the link's load (0.3 m
    from the vertical axis, along the world's y at q = 0): the link turns; the push is in the
    trace while it acts; a push on a body the rig does not have is refused."""
    config = cfg(pushes=({"at_s": 0.01, "duration_s": 0.01, "force_n": 2.0, "body": "link",
                          "point_m": (0.0, 0.0, -0.3)},))  # fmt: skip
    plant = Plant(config)
    flags = []
    for k in range(41):
        plant.step(k * MS, volts(0.0))
        flags.append(plant.signals()["plant/push_active"])
    assert flags[10:20] == [1.0] * 10 and flags[20:] == [0.0] * 21 and flags[:10] == [0.0] * 10
    assert abs(plant.signals()["plant/joint/link_velocity_rad_s"]) > 1e-3
    with pytest.raises(PlantInputError, match="needs a body of the model"):
        plant.step(41 * MS, PlantInputs(pushes=(Push(at_s=0.0, duration_s=0.1, force_n=1.0),)))


def test_the_rig_has_exactly_one_joint(cfg) -> None:
    with pytest.raises(ConfigError, match="exactly one joint"):
        Plant(cfg(joint_names=("a", "b")))


def test_rates_must_divide(cfg) -> None:
    with pytest.raises(ConfigError):
        Plant(cfg(physics_hz=1500.0))


def test_default_config_runs(run, cfg) -> None:
    out = run(cfg(), 0.01, 1.0)
    assert len(out) == 11 and out[-1].truth.t_ns == 10 * MS
