"""The plant on the COMAN body (real MuJoCo): standing, collapsing, sensors, pushes, errors."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np
import pytest
import yaml

from bus.errors import ConfigError
from bus.messages import MotorVoltages, PlantInputs, PlantOutputs, Push
from plant import ContactsConfig, FtParams, HandConfig, ImuParams, Plant, PlantConfig
from plant.errors import PlantInputError
from plant.robots.coman import MJCF
from plant.signals import BASIC_JOINT_SIGNALS

ACTUATORS = yaml.safe_load((MJCF.parents[3] / "configs/robots/coman/actuators.yaml").read_text())
G = 9.81
MS = 1_000_000


def make_config(**fields: Any) -> PlantConfig:
    """COMAN's plant as a scenario builds it (IMU, F/T, the feet's contact report)."""
    return PlantConfig.model_validate(
        {
            "actuators": ACTUATORS,
            "mjcf_path": str(MJCF),
            "imu": ImuParams(),
            "ft": FtParams(),
            "contacts": ContactsConfig(),
            **fields,
        }
    )


Controller = Callable[[Plant, PlantOutputs], np.ndarray]


def hold(plant: Plant, out: PlantOutputs) -> np.ndarray:
    """Voltages that hold every rotor at its initial angle: the motor torque is the spring
    torque (feed-forward) plus a PD on the motor angle, inverted through the motor model
    (``v = R i + k_e N θ̇``), computed from the truth."""
    a = plant.actuator
    tr = out.truth
    th = np.array(tr.motor_position_rad)
    w = np.array(tr.motor_velocity_rad_s)
    tau = np.array(tr.spring_torque_nm) + 200.0 * (plant.theta0 - th) - 5.0 * w
    r = np.array([p.resistance_ohm for p in a.params])
    return np.asarray(r * tau / a.kt_n + a.ke_n * w)


def zero(plant: Plant, out: PlantOutputs) -> np.ndarray:
    return np.zeros(plant.n_joints)


def run(
    plant: Plant,
    seconds: float,
    controller: Controller = zero,
    pushes: dict[int, tuple[Push, ...]] | None = None,
) -> list[PlantOutputs]:
    """Step a freshly reset plant from t = 0; voltages from ``controller`` each tick."""
    out = plant.step(0, PlantInputs())
    plant.theta0 = np.array(out.truth.motor_position_rad)  # type: ignore[attr-defined]
    outs = [out]
    for k in range(1, round(seconds * 1000) + 1):
        v = controller(plant, out)
        msg = MotorVoltages(k * MS, k, tuple(v.tolist()))
        out = plant.step(k * MS, PlantInputs(msg, (pushes or {}).get(k, ())))
        outs.append(out)
    return outs


@pytest.fixture(scope="module")
def standing() -> tuple[Plant, list[PlantOutputs]]:
    plant = Plant(make_config())
    return plant, run(plant, 1.5, hold)


def test_joints_are_the_mjcf_hinges_and_the_mjcf_adds_no_damping() -> None:
    plant = Plant(make_config())
    m = plant.model
    hinges = [
        mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, i)
        for i in range(m.njnt)
        if m.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE
    ]
    assert list(plant.joint_names) == hinges and len(hinges) == 23
    assert not m.dof_damping.any() and not m.dof_armature.any()
    assert not m.dof_frictionloss.any()


def test_springs_balance_gravity_at_t0_and_the_robot_does_not_drop() -> None:
    relaxed = Plant(make_config())
    out = relaxed.step(0, PlantInputs())
    tau = np.array(out.truth.spring_torque_nm)
    assert tau == pytest.approx(relaxed.gravity_torque_nm, abs=1e-9)
    knee = relaxed.joint_names.index("RKneeSag")
    assert abs(tau[knee]) > 2.0  # the knees carry real load
    # at rest and at the contacts' static deflection: (almost) no acceleration anywhere
    assert abs(relaxed.data.qacc[2]) < 0.05  # base vertical, m/s²
    assert np.abs(relaxed.data.qacc[6:]).max() < 10.0  # joints, rad/s²
    relaxed.reset(relaxed.config)
    outs = run(relaxed, 0.02, hold)
    drop = outs[0].truth.base_position_in_world_m[2] - outs[-1].truth.base_position_in_world_m[2]
    assert abs(drop) < 1e-4
    q0, q1 = (np.array(outs[i].truth.joint_position_rad) for i in (0, -1))
    assert np.abs(q1 - q0).max() < 1e-3
    # the same pose with unloaded springs sags at once: the knees fold
    loose = Plant(make_config(initial={"relax_springs": False}))
    outs = run(loose, 0.02, hold)
    q0, q1 = (np.array(outs[i].truth.joint_position_rad) for i in (0, -1))
    assert q1[knee] - q0[knee] > 0.01


def test_held_robot_stands_with_both_feet_on_the_floor(
    standing: tuple[Plant, list[PlantOutputs]],
) -> None:
    plant, outs = standing
    z0 = outs[0].truth.base_position_in_world_m[2]
    q0 = np.array(outs[0].truth.joint_position_rad)
    for out in outs[::10]:
        tr = out.truth
        assert abs(tr.base_position_in_world_m[2] - z0) < 1e-3
        assert set(tr.floor_contact_bodies) == {"LFoot", "RFoot"}
        assert np.abs(np.array(tr.joint_position_rad) - q0).max() < 0.01
        _, x, y, _ = tr.base_orientation_wxyz
        assert 2 * math.asin(min(1.0, math.hypot(x, y))) < 0.01  # upright
    # the truth's CoP is the normal-force-weighted mean of the foot's contact points
    m, d = plant.model, plant.data
    sums = {b: [0.0, np.zeros(3)] for b in ("LFoot", "RFoot")}
    f6 = np.zeros(6)
    floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    for i in range(d.ncon):
        c = d.contact[i]
        geom = c.geom2 if c.geom1 == floor else c.geom1
        body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[geom]))
        mujoco.mj_contactForce(m, d, i, f6)
        sums[body][0] += f6[0]
        sums[body][1] += f6[0] * c.pos
    sig = plant.signals()
    for foot, cop in zip(("LFoot", "RFoot"), outs[-1].truth.cop_in_world_m, strict=True):
        assert cop == pytest.approx(sums[foot][1] / sums[foot][0], abs=1e-12)
        # and the trace carries the same CoP
        assert [sig[f"plant/contact/{foot}/cop_{a}_m"] for a in "xyz"] == list(cop)
        normal = sig[f"plant/contact/{foot}/normal_force_n"]
        assert normal == pytest.approx(sums[foot][0], rel=1e-12) and normal > 50.0
    assert tuple(sig) == plant.signal_names and tuple(sig.values()) == plant.signal_values()
    # each foot's centre of pressure lies under that foot
    for cop, sole in zip(
        outs[-1].truth.cop_in_world_m, outs[-1].truth.sole_position_in_world_m, strict=True
    ):
        assert -0.07 < cop[0] - sole[0] < 0.13 and abs(cop[1] - sole[1]) < 0.05


def test_zero_voltage_collapses_onto_other_bodies() -> None:
    """Sanity that the actuators carry the robot: unpowered (back-EMF braking and friction
    only), it sinks and lands on bodies other than the feet, reported as floor contacts."""
    plant = Plant(make_config())
    outs = run(plant, 2.5, zero)
    z0 = outs[0].truth.base_position_in_world_m[2]
    assert z0 - outs[-1].truth.base_position_in_world_m[2] > 0.2
    others = set(outs[-1].truth.floor_contact_bodies) - {"LFoot", "RFoot"}
    assert others, outs[-1].truth.floor_contact_bodies
    names = plant.signal_names
    assert plant.signals()["plant/contact/other_bodies_count"] == len(others)
    assert "plant/contact/LFoot" in names


def test_ankle_ft_carries_the_weight_standing_still(
    standing: tuple[Plant, list[PlantOutputs]],
) -> None:
    plant, outs = standing
    m = plant.model
    feet = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f) for f in ("LFoot", "RFoot")]
    above_ankles = float(m.body_subtreemass[1] - sum(m.body_subtreemass[f] for f in feet))
    fz = np.mean([[r.force_n[2] for r in o.ft[:2]] for o in outs[-200:]], axis=0)
    assert [r.name for r in outs[-1].ft] == ["l_ankle", "r_ankle", "l_wrist", "r_wrist"]
    assert -fz.sum() == pytest.approx(above_ankles * G, rel=0.01)
    assert fz[0] == pytest.approx(fz[1], rel=0.1)  # symmetric stance
    # noise: seeded, per axis
    assert np.std([o.ft[0].force_n[0] for o in outs[-200:]]) > 0.1


def test_imu_arrives_at_its_own_rate(standing: tuple[Plant, list[PlantOutputs]]) -> None:
    _, outs = standing
    ticks = [k for k, o in enumerate(outs) if o.imu is not None]
    assert ticks[:4] == [0, 5, 10, 15] and all(b - a == 5 for a, b in itertools.pairwise(ticks))
    seqs = [outs[k].imu.seq for k in ticks]  # type: ignore[union-attr]
    assert seqs == list(range(len(ticks)))
    imu = outs[ticks[-1]].imu
    assert imu is not None and imu.t_ns == outs[ticks[-1]].truth.t_ns
    # standing still: the accelerometer reads +g up in the (upright) base frame
    assert imu.accel_m_s2[2] == pytest.approx(G, abs=0.3)
    assert abs(imu.orientation_wxyz[0]) > 0.99


def _airborne_push(runtime: bool) -> tuple[float, np.ndarray]:
    force, duration, at = 40.0, 0.1, 0.05
    push = Push(at_s=at, duration_s=duration, force_n=force, direction=(0.0, 1.0, 0.0))
    scripted = () if runtime else ({"at_s": at, "duration_s": duration, "force_n": force,
                                     "direction": (0.0, 1.0, 0.0)},)  # fmt: skip
    plant = Plant(make_config(initial={"sole_height_m": 1.0}, pushes=scripted))
    mass = float(plant.model.body_subtreemass[1])
    outs = run(plant, 0.2, zero, {1: (push,)} if runtime else None)
    p = np.array([o.truth.com_velocity_in_world_m_s for o in outs]) * mass
    assert not any(o.truth.floor_contact_bodies for o in outs)  # free flight
    assert any(o.truth.push_active for o in outs) and not outs[-1].truth.push_active
    return mass, p[-1] - p[0]


@pytest.mark.parametrize("runtime", [False, True], ids=["scripted", "runtime"])
def test_push_changes_the_momentum_by_force_times_duration(runtime: bool) -> None:
    mass, dp = _airborne_push(runtime)
    assert dp[1] == pytest.approx(40.0 * 0.1, rel=0.02)  # the push, N·s
    assert dp[2] == pytest.approx(-mass * G * 0.2, rel=0.01)  # gravity over 0.2 s
    assert abs(dp[0]) < 0.02


def test_bad_voltages() -> None:
    plant = Plant(make_config())
    plant.step(0, PlantInputs())
    with pytest.raises(PlantInputError, match="carries 3 voltages, expected 23"):
        plant.step(MS, PlantInputs(MotorVoltages(0, 0, (0.0, 0.0, 0.0))))
    v = [0.0] * 23
    v[4] = math.nan
    out = plant.step(MS, PlantInputs(MotorVoltages(0, 0, tuple(v))))
    assert out.truth.applied_voltage_v[4] == 0.0
    sig = plant.signals()
    assert sig[f"plant/{plant.joint_names[4]}/nan_voltage_count"] == 1.0
    assert sig["plant/nan_voltage_count"] == 1.0
    with pytest.raises(PlantInputError, match="expected t_ns=2000000"):
        plant.step(5 * MS, PlantInputs())
    with pytest.raises(PlantInputError, match="reset"):
        Plant().step(0, PlantInputs())


def test_same_seed_same_outputs_other_seed_other_noise() -> None:
    def trace(seed: int) -> tuple[list[PlantOutputs], list[list[float]]]:
        plant = Plant(make_config(seed=seed, pushes=({"at_s": 0.02, "duration_s": 0.02,
                                                          "force_n": 30.0},)))  # fmt: skip
        rng = np.random.default_rng(3)
        outs, sigs = [plant.step(0, PlantInputs())], []
        for k in range(1, 60):
            v = tuple(rng.normal(0.0, 2.0, 23).tolist())
            outs.append(plant.step(k * MS, PlantInputs(MotorVoltages(k * MS, k, v))))
            sigs.append(list(plant.signals().values()))
        return outs, sigs

    a, sa = trace(11)
    b, sb = trace(11)
    c, _ = trace(12)
    assert a == b and sa == sb
    assert [o.truth for o in a] == [o.truth for o in c]  # physics does not depend on the seed
    assert [o.sensors.torque_nm for o in a] != [o.sensors.torque_nm for o in c]


def test_signals_have_a_fixed_order() -> None:
    plant = Plant(make_config())
    plant.step(0, PlantInputs())
    keys = list(plant.signals())
    assert keys == list(plant.signal_names)
    assert keys[: len(BASIC_JOINT_SIGNALS)] == [f"plant/WaistSag/{s}" for s in BASIC_JOINT_SIGNALS]
    # + the two feet's CoP (x, y, z) and normal force
    assert len(keys) == 23 * len(BASIC_JOINT_SIGNALS) + 16 + 6 + 2
    feet = ("LFoot", "RFoot")
    assert keys[-8:-2] == [f"plant/contact/{f}/cop_{a}_m" for f in feet for a in "xyz"]
    assert keys[-2:] == [f"plant/contact/{f}/normal_force_n" for f in feet]
    assert all(isinstance(v, float) for v in plant.signals().values())


def test_stability_check_names_the_too_stiff_joint() -> None:
    cfg = make_config(
        actuators={**ACTUATORS, "overrides": {"RShYaw": {"spring_stiffness_nm_rad": 2.0e4}}}
    )
    with pytest.raises(ConfigError, match=r"joint RShYaw: spring 20000"):
        Plant(cfg)
    # at the same stiffness a 10 kHz physics would do (ω·dt scales with dt)
    Plant(cfg.model_copy(update={"physics_hz": 10000.0, "tick_hz": 1000.0}))


def test_config_errors() -> None:
    missing = {
        **ACTUATORS,
        "joints": {k: v for k, v in ACTUATORS["joints"].items() if k != "LElbj"},
    }
    with pytest.raises(ConfigError, match=r"missing \['LElbj'\]"):
        Plant(make_config(actuators=missing))
    with pytest.raises(ValueError, match="unknown actuator fields"):
        make_config(actuators={**ACTUATORS, "overrides": {"LElbj": {"stiffness": 1.0}}})
    with pytest.raises(ValueError, match="exactly one of mjcf_path, mjcf_xml and rig"):
        PlantConfig.model_validate({"actuators": ACTUATORS})
    with pytest.raises(ConfigError, match="unknown joints"):
        Plant(make_config(initial={"joint_positions_rad": {"Knee": 0.3}}))
    xml = MJCF.read_text()
    assert Plant(make_config(mjcf_path=None, mjcf_xml=xml)).n_joints == 23
    # the sole pairs' 2 ms friction time constant needs dt <= 1 ms
    with pytest.raises(
        ConfigError, match=r"'[lr]_sole_pad_floor'.*raise physics_hz to at least 1000"
    ):
        Plant(make_config(physics_hz=500.0, tick_hz=500.0))


def _with_support(pos: str, size: str) -> str:
    box = f'<body name="table" pos="{pos}"><geom name="table" type="box" size="{size}"/></body>'
    return MJCF.read_text().replace("<worldbody>", "<worldbody>" + box, 1)


def test_a_support_carries_what_rests_on_it_and_reports_its_normal_force() -> None:
    """Dropped from 2 cm onto a plate 1 cm thick (a support, not the floor) and held: the
    plate's normal force goes from 0 in the air to the robot's weight; no floor contact."""
    xml = _with_support("0.03 0 0.005", "0.3 0.3 0.005")  # top at z = 1 cm
    config = make_config(mjcf_path=None, mjcf_xml=xml, initial={"sole_height_m": 0.02})
    key = "plant/contact/support_normal_force_n"
    plant = Plant(config)
    run(plant, 0.01, hold)
    assert plant.signals()[key] == 0.0
    plant = Plant(config)
    run(plant, 1.5, hold)
    weight = float(mujoco.mj_getTotalmass(plant._model)) * G
    assert plant.signals()[key] == pytest.approx(weight, rel=0.05)
    assert plant.signals()["plant/contact/other_bodies_count"] == 0.0
    assert plant.signals()["plant/contact/LFoot"] == 0.0  # the flags are floor contacts


def test_a_support_touching_the_robot_at_reset_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"'table' touches the robot's R\w+ in the initial pose"):
        Plant(make_config(mjcf_path=None, mjcf_xml=_with_support(
            "0.08 -0.1558 0.19", "0.06 0.06 0.20")))  # fmt: skip


def _sole_tilt_and_cop_y(out: PlantOutputs) -> list[tuple[float, float]]:
    """Per foot: the sole's tilt (its z axis against the vertical, rad) and the CoP's lateral
    coordinate in the sole frame (m; NaN off the floor)."""
    tr = out.truth
    res = []
    for q, p, cop in zip(
        tr.sole_orientation_wxyz, tr.sole_position_in_world_m, tr.cop_in_world_m, strict=True
    ):
        w, x, y, z = q
        R = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
            ]
        )
        local = R.T @ (np.array(cop) - np.array(p))
        res.append((math.acos(min(1.0, R[2, 2])), float(local[1])))
    return res


def test_a_pushed_robot_rolls_its_feet_onto_their_edges() -> None:
    """The soft soles (paper Fig. 3, 5): standing, the feet sit flat with the CoP well inside;
    pushed sideways (60 N for 0.15 s, the joints held stiff, so the robot tips as one body),
    the CoPs go to the soles' edges (±0.05 m) the push points to and the feet roll about them
    by degrees, without leaving the floor."""
    plant = Plant(make_config())
    push = Push(at_s=0.1, duration_s=0.15, force_n=60.0, direction=(0.0, 1.0, 0.0))
    outs = run(plant, 0.4, hold, pushes={100: (push,)})
    before = _sole_tilt_and_cop_y(outs[100])
    assert all(t < math.radians(0.3) and abs(y) < 0.02 for t, y in before), before
    during = [_sole_tilt_and_cop_y(o) for o in outs[100:]]
    reached = []
    for foot in range(2):
        tilt = [d[foot][0] for d in during]
        cop_y = [d[foot][1] for d in during]
        assert all(math.isfinite(y) for y in cop_y)  # on the floor throughout
        k = int(np.argmax(tilt))
        assert math.degrees(tilt[k]) > 1.0, (foot, math.degrees(tilt[k]))
        assert cop_y[k] > 0.04, (foot, cop_y[k])  # most tilted with the CoP at its edge
        reached.append(max(cop_y))
    assert max(reached) > 0.049, reached


def test_a_hand_holds_a_coman_joint_like_the_rigs() -> None:
    """The hand is a plant option on any robot: on RElbj (at -0.3 rad in the default pose) it
    adds ``-k (q - q_hold) - d q̇`` to that joint's applied force, from the state it reads,
    pulls the elbow towards the held angle, and is traced on that joint only."""
    phase = {"start_s": 0.0, "end_s": 1.0, "stiffness_nm_rad": 50.0, "damping_nm_s_rad": 2.0,
             "hold_position_rad": 0.0}  # fmt: skip
    plant = Plant(make_config(hand=HandConfig(joint="RElbj", phases=(phase,))))
    j = plant.joint_names.index("RElbj")
    outs = run(plant, 0.3, hold)
    names, sig = plant.signal_names, plant.signals()
    assert [n for n in names if "hand" in n] == [
        "plant/RElbj/hand_torque_nm",
        "plant/RElbj/hand_active",
    ]
    tr = outs[-1].truth
    q, qd = tr.joint_position_rad[j], tr.joint_velocity_rad_s[j]
    tau_h = sig["plant/RElbj/hand_torque_nm"]
    assert tau_h == -50.0 * (q - 0.0) - 2.0 * qd and sig["plant/RElbj/hand_active"] == 1.0
    dof = int(plant.model.jnt_dofadr[plant.model.joint("RElbj").id])
    assert plant.data.qfrc_applied[dof] == tr.spring_torque_nm[j] + tau_h
    free = run(Plant(make_config()), 0.3, hold)[-1].truth.joint_position_rad[j]
    assert abs(free + 0.3) < 0.01 and q - free > 0.02  # held towards 0 against the spring


def test_imu_ft_and_contact_report_are_there_when_configured() -> None:
    plant = Plant(make_config(imu=None, ft=None, contacts=None))
    out = plant.step(0, PlantInputs())
    assert out.imu is None and out.ft == ()
    assert out.truth.floor_contact_bodies == () and out.truth.cop_in_world_m == ()
    names = plant.signal_names
    assert not [n for n in names if n.startswith("plant/contact/")]
    assert names[23 * len(BASIC_JOINT_SIGNALS) :] == (
        "plant/base/position_x_m", "plant/base/position_y_m", "plant/base/position_z_m",
        "plant/base/orientation_w", "plant/base/orientation_x", "plant/base/orientation_y",
        "plant/base/orientation_z", "plant/com/position_x_m", "plant/com/position_y_m",
        "plant/com/position_z_m", "plant/push_active", "plant/nan_voltage_count",
    )  # fmt: skip
    # without the feet it is not standing: the springs start unloaded, the base is placed on
    # the floor, not settled into it
    assert not plant.gravity_torque_nm.any()
