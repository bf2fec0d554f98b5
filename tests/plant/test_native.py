"""The native actuators and sensors (``hw_native``, plant/native.py) against their numpy
references, side by side: bit-identical states and readings, not merely close.

Random parameters within the config validators' ranges (``ActuatorParams``, ``SensorParams``,
``FtParams``), random voltages (inside and beyond the supply, ±inf as the plant passes them),
stuck and slipping rotors, the current limit, the Stribeck solver, many substeps.
"""

from __future__ import annotations

import subprocess
import sys

import mujoco
import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import plant.native as native
from plant.actuator_array import ActuatorArray
from plant.config import ActuatorParams, FtParams, SensorParams
from plant.native import NativeActuatorArray, NativeFtSensors, NativeJointSensorArray
from plant.sensor_arrays import FtSensors, JointSensorArray

Array = npt.NDArray[np.float64]
DT = 5e-4
SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def same_bits(a: Array, b: Array) -> bool:
    """Equal bit for bit (NaN: any NaN matches any NaN, the payload is not the model's)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    both_nan = np.isnan(a) & np.isnan(b)
    return bool(np.all((a.view(np.int64) == b.view(np.int64)) | both_nan))


def assert_same_state(ref: ActuatorArray, nat: NativeActuatorArray, what: str) -> None:
    for name in ("theta", "theta_dot", "current", "voltage", "_v_over_r"):
        r, n = getattr(ref, name), getattr(nat, name)
        assert same_bits(r, n), f"{what}: {name} differs\nref {r!r}\nnat {n!r}"


def _log_uniform(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(np.log10(lo), np.log10(hi)).map(lambda e: float(10.0**e))


@st.composite
def actuator_params(draw: st.DrawFn, stribeck: bool) -> ActuatorParams:
    """One joint, each field within (a physical slice of) its validator's range, with the
    boundary values the validators allow: L = 0, τ_co = 0, τ_v = 0, d_s = 0."""
    return ActuatorParams(
        gear_ratio=draw(_log_uniform(5.0, 300.0)),
        torque_constant_nm_a=draw(_log_uniform(5e-3, 0.5)),
        back_emf_v_s_rad=draw(_log_uniform(5e-3, 0.5)),
        resistance_ohm=draw(_log_uniform(0.05, 20.0)),
        inductance_h=draw(st.one_of(st.just(0.0), _log_uniform(1e-6, 1e-2))),
        rotor_inertia_kg_m2=draw(_log_uniform(1e-7, 1e-4)),
        coulomb_friction_nm=draw(st.one_of(st.just(0.0), _log_uniform(1e-3, 5.0))),
        viscous_friction_nm_s_rad=draw(st.one_of(st.just(0.0), _log_uniform(1e-3, 5.0))),
        stribeck_extra_nm=draw(st.one_of(st.just(0.0), _log_uniform(1e-3, 2.0)))
        if stribeck
        else 0.0,
        stribeck_velocity_rad_s=draw(_log_uniform(1e-3, 1.0)),
        friction_smoothing_rad_s=draw(_log_uniform(1e-8, 1e-2)),
        spring_stiffness_nm_rad=draw(_log_uniform(1.0, 5000.0)),
        spring_damping_nm_s_rad=draw(st.one_of(st.just(0.0), _log_uniform(1e-3, 5.0))),
        supply_voltage_v=draw(_log_uniform(3.0, 60.0)),
        current_limit_a=draw(_log_uniform(0.1, 40.0)),
    )


def drive(
    params: list[ActuatorParams], seed: int, n_sub: int, with_nan: bool = False
) -> tuple[ActuatorArray, NativeActuatorArray, dict[str, int]]:
    """Reference and native side by side over ``n_sub`` substeps (a new held voltage every
    tick of 2 substeps, regimes of 30 ticks), returning both and what was covered: the most
    Newton iterations of one substep, the substeps with a joint at its current limit, stuck
    and slipping joint-substeps."""
    n = len(params)
    ref = ActuatorArray(params, DT)
    nat = NativeActuatorArray(params, DT)
    rng = np.random.default_rng(seed)
    q0 = rng.uniform(-2.0, 2.0, n)
    w0 = rng.normal(0.0, 1.0, n) * (rng.random(n) < 0.5)
    i0 = rng.normal(0.0, 2.0, n)
    ref.set_state(q0, w0, i0)
    nat.set_state(q0, w0, i0)
    v_sup = np.array([p.supply_voltage_v for p in params])
    i_lim = np.array([p.current_limit_a for p in params])
    c_co = np.array([p.coulomb_friction_nm for p in params])
    stiction = 20.0 * np.array([p.friction_smoothing_rad_s for p in params])
    seen = {"most_iterations": 0, "at_current_limit": 0, "stuck": 0, "slipping": 0}
    tau_r = np.zeros(n)
    tau_n = np.zeros(n)
    q = q0.copy()
    for k in range(n_sub):
        if k % 60 == 0:
            # regimes of 30 ticks: stuck (tiny voltages), moving, saturating, ±inf, zero
            regime = int(rng.integers(0, 5))
        if k % 2 == 0:
            if regime == 0:
                v = rng.normal(0.0, 0.01, n) * v_sup
            elif regime == 1:
                v = rng.normal(0.0, 0.3, n) * v_sup
            elif regime == 2:
                v = rng.normal(0.0, 3.0, n) * v_sup
            elif regime == 3:
                v = rng.choice([np.inf, -np.inf, 0.0, 1.0], n) * v_sup
            else:
                v = np.zeros(n)
            if with_nan and rng.random() < 0.2:
                v[rng.integers(0, n)] = np.nan
            ref.hold_voltages(v)
            nat.hold_voltages(v)
            assert_same_state(ref, nat, f"hold_voltages at substep {k}")
        # the link: near the rotor (spring loads of either sign), sometimes far (slipping);
        # still and close in the quiet regimes (rotors held by stiction)
        quiet = regime in (0, 4)
        spread = 10.0 ** rng.uniform(-7, -4) if quiet else 10.0 ** rng.uniform(-6, -1)
        # (q̇ near θ̇: the spring damping then stays a bounded load, as with a real link)
        q = ref.theta + rng.normal(0.0, spread, n)
        qd = ref.theta_dot + rng.normal(0.0, 1e-4 if quiet else 1.0, n) * (rng.random(n) < 0.7)
        ref.spring_torque(q, qd, out=tau_r)
        out = nat.spring_torque(q, qd, out=tau_n)
        assert out is tau_n
        assert same_bits(tau_r, tau_n), f"spring torque at substep {k}"
        ref.substep_held(tau_r)
        nat.substep_held(tau_n)
        assert_same_state(ref, nat, f"substep {k}")
        seen["most_iterations"] = max(seen["most_iterations"], nat.core.last_iterations)
        seen["at_current_limit"] += int(np.any(np.abs(nat.current) == i_lim))
        rest = (np.abs(nat.theta_dot) < stiction) & (c_co > 0)  # tanh(w/ε) not saturated
        seen["stuck"] += int(rest.sum())
        seen["slipping"] += int((~rest & (c_co > 0)).sum())
    return ref, nat, seen


@SETTINGS
@given(
    params=st.lists(actuator_params(stribeck=False), min_size=1, max_size=23),
    seed=st.integers(0, 2**32 - 1),
)
def test_coulomb_actuators_are_bit_identical(params: list[ActuatorParams], seed: int) -> None:
    ref, nat, _ = drive(params, seed, 240)
    assert not nat.core.has_stribeck
    # the derived outputs follow from identical states
    assert same_bits(ref.friction, nat.friction)
    assert same_bits(ref.motor_torque, nat.motor_torque)


@SETTINGS
@given(
    params=st.lists(actuator_params(stribeck=True), min_size=1, max_size=23),
    seed=st.integers(0, 2**32 - 1),
)
def test_stribeck_actuators_are_bit_identical(params: list[ActuatorParams], seed: int) -> None:
    ref, nat, _ = drive(params, seed, 240)
    assert same_bits(ref.friction, nat.friction)  # the native friction_torque, Stribeck too


@settings(max_examples=15, deadline=None)
@given(
    params=st.lists(actuator_params(stribeck=False), min_size=1, max_size=8),
    seed=st.integers(0, 2**32 - 1),
)
def test_nan_voltages_propagate_as_in_the_reference(
    params: list[ActuatorParams], seed: int
) -> None:
    """The plant replaces NaN by 0 V before the actuators see it; handed one anyway, both
    implementations propagate it identically (and keep the other joints' results)."""
    drive(params, seed, 120, with_nan=True)


def test_coman_like_joints_many_substeps() -> None:
    """23 COMAN-like joints (the friction of the configs), 4000 substeps through every regime:
    stuck rotors (several Newton iterations), moving ones, the current limit."""
    rng = np.random.default_rng(3)
    params = [
        ActuatorParams(
            gear_ratio=float(rng.uniform(50, 160)),
            coulomb_friction_nm=float(rng.uniform(0.0, 1.5)) if j != 4 else 0.0,
            inductance_h=0.0 if j == 5 else float(rng.uniform(2e-4, 1e-3)),
            spring_stiffness_nm_rad=float(rng.uniform(100, 800)),
            current_limit_a=float(rng.uniform(4, 12)),
        )
        for j in range(23)
    ]
    _, _, seen = drive(params, 11, 4000)
    assert seen["most_iterations"] >= 3, seen  # multi-iteration Newton (rotors at stiction)
    assert seen["at_current_limit"] > 100, seen
    assert seen["stuck"] > 1000 and seen["slipping"] > 1000, seen


def test_substep_spring_is_substep_then_spring_torque() -> None:
    """The plant's fused call = ``substep_held`` then ``spring_torque`` (and the copy)."""
    rng = np.random.default_rng(8)
    params = [ActuatorParams(coulomb_friction_nm=float(c)) for c in rng.uniform(0, 1, 23)]
    ref = ActuatorArray(params, DT)
    nat = NativeActuatorArray(params, DT)
    for a in (ref, nat):
        a.reset(np.linspace(-1, 1, 23))
    tau_r = np.zeros(23)
    tau_n = np.zeros(23)
    qfrc = np.full(23, np.nan)
    for k in range(500):
        v = rng.normal(0.0, 5.0, 23)
        q = ref.theta + rng.normal(0, 1e-3, 23)
        qd = rng.normal(0, 0.5, 23)
        if k % 2 == 0:
            ref.hold_voltages(v)
            nat.hold_voltages(v)
        ref.substep_held(tau_r)
        ref.spring_torque(q, qd, out=tau_r)
        nat.substep_spring(tau_n, q, qd, qfrc)
        assert_same_state(ref, nat, f"substep {k}")
        assert same_bits(tau_r, tau_n) and same_bits(qfrc, tau_n)


def test_numpy_kernels_are_element_wise() -> None:
    """The native core calls numpy's float64 tanh/arctanh/exp loops on whole arrays: the
    scheme needs each element's result to be independent of the array around it."""
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.normal(0, 3, 4000), 10.0 ** rng.uniform(-300, 1, 1000)])
    x[::7] *= -1
    for f, arg in ((np.tanh, x), (np.arctanh, np.tanh(x) * 0.999), (np.exp, -x * x)):
        whole = f(arg)
        for size in (1, 3, 23):
            parts = np.concatenate([f(arg[i : i + size]) for i in range(0, 1000, size)])
            assert same_bits(whole[: len(parts)], parts), (f.__name__, size)


def test_bad_inputs_are_refused() -> None:
    nat = NativeActuatorArray([ActuatorParams()] * 3, DT)
    with pytest.raises(ValueError, match="expected 3"):
        nat.core.substep_held(np.zeros(2))
    with pytest.raises(ValueError, match="contiguous"):
        nat.core.substep_held(np.zeros(6)[::2])
    with pytest.raises(TypeError):
        nat.core.substep_held(np.zeros(3, dtype=np.float32))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="expected 3 positions"):
        nat.reset(np.zeros(2))
    with pytest.raises(ValueError):
        NativeActuatorArray([], DT)
    coeffs = nat.coefficients()
    hw = native.hw_native
    with pytest.raises(ValueError, match="unknown coefficient"):
        hw.ActuatorArrayCore(DT, {**coeffs, "typo": coeffs["c"]}, *[np.zeros(3)] * 5)
    with pytest.raises(ValueError, match="'c' missing"):
        del coeffs["c"]
        hw.ActuatorArrayCore(DT, coeffs, *[np.zeros(3)] * 5)


def test_missing_or_stale_native_module_says_make_setup() -> None:
    """Importing the plant's native classes without a usable hw_native is a NativeModuleError
    (bus.native's), for a missing module and for one built from older sources."""
    for fake, expect in (("None", "not installed"), ("types.ModuleType('hw_native')", "has no")):
        code = (
            f"import sys, types; sys.modules['hw_native'] = {fake}\n"
            "from bus.errors import NativeModuleError\n"
            "try:\n    import plant.native\n"
            "except NativeModuleError as e:\n    print('OK', e)\n"
        )
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        assert out.stdout.startswith("OK"), out.stderr
        assert expect in out.stdout and "make setup" in out.stdout


# ---------------------------------------------------------------------- sensors


@st.composite
def sensor_params(draw: st.DrawFn) -> SensorParams:
    return SensorParams(
        motor_encoder_counts_per_rev=draw(st.integers(1, 2**20)),
        link_encoder_counts_per_rev=draw(st.integers(1, 2**18)),
        torque_resolution_nm=draw(_log_uniform(1e-5, 1.0)),
        torque_noise_std_nm=draw(st.one_of(st.just(0.0), _log_uniform(1e-5, 1.0))),
        current_resolution_a=draw(_log_uniform(1e-6, 0.1)),
        current_noise_std_a=draw(st.one_of(st.just(0.0), _log_uniform(1e-6, 0.1))),
    )


@settings(max_examples=25, deadline=None)
@given(
    params=st.lists(sensor_params(), min_size=1, max_size=23),
    gear=_log_uniform(1.0, 300.0),
    seed=st.integers(0, 2**63 - 1),
)
def test_joint_sensors_are_bit_identical(
    params: list[SensorParams], gear: float, seed: int
) -> None:
    n = len(params)
    names = [f"j{k}" for k in range(n)]
    gears = [gear * (1 + k) for k in range(n)]
    ref = JointSensorArray(params, gears, seed, names)
    nat = NativeJointSensorArray(params, gears, seed, names)
    rng = np.random.default_rng(seed % 1000)
    ts = ref.torque_step_nm
    for k in range(1100):  # past the first noise block (1024 ticks)
        x = rng.normal(0.0, 10.0 ** rng.uniform(-4, 2), (4, n))
        if k % 5 == 0:  # exact halves and whole steps (rounding: halves up), and -0.0
            x[2] = (rng.integers(-50, 50, n) + rng.choice([0.0, 0.5], n)) * ts
            x[0] = -0.0
        a = ref.read(*x)
        b = nat.read(*x)
        for r, s in zip(a, b, strict=True):
            assert same_bits(r, s), k


_FT_XML = """<mujoco><worldbody>
  <body name="b" pos="0 0 1"><freejoint/><geom type="box" size=".1 .1 .1" mass="2"/>
    <site name="{a}"/><site name="{b}" pos="0 0 -.1"/></body>
</worldbody><sensor>
  <force name="{a}_force" site="{a}"/><torque name="{a}_torque" site="{a}"/>
  <accelerometer name="acc" site="{a}"/>
  <force name="{b}_force" site="{b}"/><torque name="{b}_torque" site="{b}"/>
</sensor></mujoco>"""


@settings(max_examples=10, deadline=None)
@given(
    f_std=st.one_of(st.just(0.0), _log_uniform(1e-4, 10.0)),
    t_std=st.one_of(st.just(0.0), _log_uniform(1e-4, 1.0)),
    seed=st.integers(0, 2**63 - 1),
)
def test_ft_sensors_are_bit_identical(f_std: float, t_std: float, seed: int) -> None:
    model = mujoco.MjModel.from_xml_string(_FT_XML.format(a="l_ankle", b="r_ankle"))
    data = mujoco.MjData(model)
    params = FtParams(
        force_noise_std_n=f_std, torque_noise_std_nm=t_std, sites=("r_ankle", "l_ankle")
    )
    ref = FtSensors(model, params, seed)
    nat = NativeFtSensors(model, params, seed)
    for k in range(1030):
        if k % 100 == 0:
            mujoco.mj_step(model, data)
        a = ref.read(k, data.sensordata)
        b = nat.read(k, data.sensordata)
        assert a == b
        assert all(
            same_bits(np.array(x.force_n), np.array(y.force_n)) for x, y in zip(a, b, strict=True)
        )
