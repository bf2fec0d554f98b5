"""Type stubs of ``hw_native``, humanoid-hil's native hardware side (``native/src``).

maturin installs this file with the module, so ``make typecheck`` checks the callers. Keep
it in step with the ``#[pyfunction]``/``#[pymethods]`` signatures; each concept has its own
section: keep a section's edits inside its markers.
"""

from collections.abc import Callable, Iterable, Sequence
from typing import Any, final

import numpy as np
import numpy.typing as npt

_F64 = npt.NDArray[np.float64]

def version() -> str:
    """The crate version of the build."""

# ----------------------------------------------------------------- codecs (codec.rs)

def codec_messages() -> list[tuple[str, int, int, bool, list[tuple[str, float, int, bool, bool]]]]:
    """Every frame id the native codecs know: ``(name, frame_id, length, is_fd, signals)``,
    signals ``(name, scale, bits, signed, is_float)`` in byte order."""

def pack_values(frame_id: int, values: Sequence[float]) -> bytes:
    """One frame from its signals' physical values in byte order (``pack_values_<n>`` of
    ``bus.can.codec_generated``); ValueError/OverflowError where the Python codec raises."""

def unpack_values(frame_id: int, data: bytes) -> tuple[float, ...]:
    """A frame's signals' physical values in byte order; ValueError for an id outside the
    protocol or a wrong length."""

def pack_batch(frame_ids: Sequence[int], values: Sequence[Sequence[float]]) -> list[bytes]:
    """:func:`pack_values` over pairs."""

def unpack_batch(frame_ids: Sequence[int], datas: Sequence[bytes]) -> list[tuple[float, ...]]:
    """:func:`unpack_values` over pairs."""

# ----------------------------------------------------------------- board host (board_host.rs)

class BoardParams:
    """One board's configuration as plain numbers (``boards.host.board_params``)."""

    def __init__(
        self,
        *,
        node_id: int,
        joint_index: int,
        law: int,
        kp_v_per_nm: float,
        ki_v_per_nm_s: float,
        coulomb_factor: float,
        observer_gain_rad_s: float,
        velocity_filter_hz: float,
        friction_estimate_limit_nm: float | None,
        gear_ratio: float,
        torque_constant_nm_a: float,
        back_emf_v_s_rad: float,
        resistance_ohm: float,
        rotor_inertia_kg_m2: float,
        coulomb_friction_nm: float,
        viscous_friction_nm_s_rad: float,
        watchdog_ns: int,
        torque_limit_nm: float,
        voltage_limit_v: float,
        accel_limit_rad_s2: float,
        position_min_rad: float,
        position_max_rad: float,
        current_limit_a: float,
        position_kp_v_per_rad: float,
        position_kd_v_s_per_rad: float,
        damping_v_s_per_rad: float,
    ) -> None: ...
    @property
    def node_id(self) -> int: ...
    @property
    def joint_index(self) -> int: ...

class BoardHostCore:
    """Every board of one CAN bus: firmware, frame dispatch and STATUS encoding."""

    def __init__(
        self,
        boards: Sequence[BoardParams],
        period_ns: int,
        fd: bool,
        n_joints: int,
        foreign_node_ids: Sequence[int],
        frame_type: Any,
    ) -> None: ...
    def dispatch(
        self, t_ns: int, frames: Sequence[Any], start: int = 0
    ) -> tuple[int, int, int, float, int] | None:
        """Dispatch ``frames[start:]``; stops at a CONFIG frame for one of the boards and
        returns ``(frame_index, board_index, param_id, value, seq)``, else None."""
    def reject_config(self, board_index: int) -> None: ...
    def apply_config(self, board_index: int, params: BoardParams) -> None: ...
    def step(self, t_ns: int, sensors: Any | None) -> tuple[tuple[float, ...], tuple[Any, ...]]:
        """Step every board: ``(voltages of all n_joints, STATUS frames)``."""
    def signal_values(self) -> tuple[float, ...]: ...
    @property
    def counters(self) -> tuple[int, int, int]: ...
    @property
    def node_ids(self) -> list[int]: ...
    @property
    def joint_indices(self) -> list[int]: ...
    @staticmethod
    def counter_names() -> list[str]: ...
    def board_snapshot(self, board_index: int) -> dict[str, Any]: ...
    def __len__(self) -> int: ...

# ==== CAN wire model and endpoint core (native/src/{can_timing,wire,link,endpoint}.rs) ====

#: A delivery: ``(tag, arbitration_id, n_bytes, queued_ns, start_ns, end_ns, late)``, the
#: field order of ``bus.can.bus_model.Delivery``.
_Delivery = tuple[Any, int, int, int, int, int, bool]
#: A finished cycle: ``(cycle, start_ns, busy_ns, load, frames, late_frames)``, the field
#: order of ``bus.can.bus_model.CycleReport``.
_CycleReport = tuple[int, int, int, float, int, int]

def can_frame_time_ns(
    dlc_bytes: int,
    fd: bool,
    brs: bool = True,
    nominal_bps: int = 1_000_000,
    data_bps: int = 5_000_000,
    stuffing: bool = True,
) -> int:
    """``bus.can.timing.frame_time_ns``: worst-case wire time incl. intermission, ns.
    Raises ``bus.errors.FrameLengthError`` (too long) or ValueError (bit rate ≤ 0)."""

@final
class WireModel:
    """``bus.can.bus_model.CanBusModel`` natively (the same semantics; tags are any object).
    Times are integer ns; deliveries and reports are plain tuples."""

    name: str
    cycle_hz: float
    def __init__(
        self,
        name: str,
        fd: bool = True,
        nominal_bps: int = 1_000_000,
        data_bps: int = 5_000_000,
        cycle_hz: float = 1000.0,
        keep_reports: bool = False,
    ) -> None: ...
    @classmethod
    def from_config(cls, cfg: Any, keep_reports: bool = False) -> WireModel:
        """The model of a ``bus.config.CanBusConfig``."""
    @property
    def fd(self) -> bool: ...
    @property
    def nominal_bps(self) -> int: ...
    @property
    def data_bps(self) -> int: ...
    @property
    def period_ns(self) -> int: ...
    @property
    def keep_reports(self) -> bool: ...
    @property
    def frames(self) -> int: ...
    @property
    def late_frames(self) -> int: ...
    @property
    def deadline_misses(self) -> int: ...
    @property
    def late_arrivals(self) -> int: ...
    @property
    def bus_load(self) -> float: ...
    @property
    def bus_load_max(self) -> float: ...
    @property
    def busy_ns_total(self) -> int: ...
    @property
    def backlog(self) -> int: ...
    @property
    def reports(self) -> list[_CycleReport]: ...
    @property
    def last_report(self) -> _CycleReport | None: ...
    @property
    def counters(self) -> dict[str, float]: ...
    def frame_time_ns(self, n_bytes: int) -> int: ...
    def queue(self, t_ns: int, arbitration_id: int, n_bytes: int, tag: Any = None) -> None: ...
    def advance(self, horizon_ns: int) -> list[_Delivery]: ...
    def drain(self) -> list[_Delivery]: ...
    def schedule(self, frames: Iterable[Any]) -> list[int]: ...

@final
class LinkDraws:
    """``bus.link.LinkModel.next_delay_ns`` over a block source (``LinkModel.draw_block``)."""

    def __init__(
        self,
        latency_ns: int,
        loss_probability: float,
        draw_block: Callable[[], tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]],
        duplicate_probability: float = 0.0,
        reorder_probability: float = 0.0,
        reorder_delay_ns: int = 0,
    ) -> None: ...
    def next_delivery(self) -> tuple[int, int]: ...
    def next_delay_ns(self) -> int | None: ...
    def delays_ns(self, n: int) -> list[int | None]: ...
    @property
    def lost(self) -> int: ...
    @property
    def duplicated(self) -> int: ...
    @property
    def reordered(self) -> int: ...
    @property
    def delivered(self) -> int: ...

@final
class EndpointCore:
    """The per-frame core of ``bus.can.endpoint.CanEndpoint`` (see native/src/endpoint.rs)."""

    def __init__(
        self,
        *,
        bus_name: str,
        fd: bool,
        nominal_bps: int,
        data_bps: int,
        cycle_hz: float,
        role_rank: int,
        rx_period_ns: int,
        sim_timestamps: bool,
        latency_ns: int,
        loss_probability: float,
        duplicate_probability: float,
        reorder_probability: float,
        reorder_delay_ns: int,
        draw_block: Callable[[], tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]],
        frame_cls: Callable[[int, bytes, int, bool], Any],
        sink: Callable[..., Any],
        sink_batch: bool,
        keep_reports: bool = False,
    ) -> None: ...
    def send(self, frames: Sequence[Any], t_ns: int) -> None:
        """Put ``frames`` on the bus at ``t_ns`` through the sink; keep them as own frames."""
    def receive(self, t_ns: int, msgs: list[Any]) -> tuple[Any, ...]:
        """The frames usable at ``t_ns``, given the messages drained since the last call."""
    @property
    def pending(self) -> int: ...
    def counter_values(self) -> tuple[float, ...]: ...
    @property
    def frames_sent(self) -> int: ...
    @property
    def frames_received(self) -> int: ...
    @property
    def frames_delivered(self) -> int: ...
    @property
    def frames_lost(self) -> int: ...
    @property
    def frames_duplicated(self) -> int: ...
    @property
    def frames_reordered(self) -> int: ...
    @property
    def malformed(self) -> int: ...
    # the wire model's view
    @property
    def frames(self) -> int: ...
    @property
    def late_frames(self) -> int: ...
    @property
    def deadline_misses(self) -> int: ...
    @property
    def late_arrivals(self) -> int: ...
    @property
    def bus_load(self) -> float: ...
    @property
    def bus_load_max(self) -> float: ...
    @property
    def busy_ns_total(self) -> int: ...
    @property
    def backlog(self) -> int: ...
    @property
    def period_ns(self) -> int: ...
    @property
    def reports(self) -> list[_CycleReport]: ...
    @property
    def last_report(self) -> _CycleReport | None: ...
    @property
    def counters(self) -> dict[str, float]: ...
    def frame_time_ns(self, n_bytes: int) -> int: ...

# ==== end of CAN wire model and endpoint core ====

# ==== BEGIN plant: actuators and joint/F/T sensors (native/src/actuator.rs, sensors.rs) ====
# The references (test oracles): plant.actuator_array.ActuatorArray,
# plant.coman_sensors.JointSensorArray, plant.coman_sensors.FtSensors; the Python wrappers:
# plant.native. All arrays float64, 1-d of length n (one per joint), C-contiguous.

class ActuatorArrayCore:
    """``ActuatorArray``'s hot path, bit-identical, on the reference's own state arrays
    (``theta`` rad, ``theta_dot`` rad/s, ``current`` A, ``voltage`` V, ``v_over_r`` A), which
    it updates in place."""

    def __init__(
        self,
        dt_s: float,
        coefficients: dict[str, _F64],
        theta: _F64,
        theta_dot: _F64,
        current: _F64,
        voltage: _F64,
        v_over_r: _F64,
    ) -> None: ...
    @property
    def n_joints(self) -> int: ...
    @property
    def has_stribeck(self) -> bool: ...
    @property
    def last_iterations(self) -> int:
        """Newton iterations of the last substep's friction solve."""
    def hold_voltages(self, voltages_v: _F64) -> None:
        """Saturate at ±supply into ``voltage`` (NaN already replaced), ``v/R`` for the tick."""
    def substep_held(self, spring_torque_nm: _F64) -> None:
        """One physics step of every joint under the held voltages."""
    def spring_torque(
        self, q_rad: _F64, q_dot_rad_s: _F64, out: _F64, copy_to: _F64 | None = None
    ) -> None:
        """``k_s (θ - q) + d_s (θ̇ - q̇)`` N·m into ``out`` (and ``copy_to``)."""
    def friction_torque(self, velocity_rad_s: _F64, out: _F64) -> None:
        """``τ_fric(w)`` N·m into ``out`` (not ``velocity_rad_s``)."""
    def substep_spring(self, tau: _F64, q_rad: _F64, q_dot_rad_s: _F64, copy_to: _F64) -> None:
        """``substep_held(tau)``, then the new state's spring torque into ``tau`` and
        ``copy_to``."""

class JointSensorCore:
    """``JointSensorArray.read``'s quantisation: encoders (floor), torque and current (noise,
    then nearest step)."""

    def __init__(
        self,
        motor_step_rad: _F64,
        link_step_rad: _F64,
        torque_step_nm: _F64,
        current_step_a: _F64,
        torque_std_nm: _F64,
        current_std_a: _F64,
    ) -> None: ...
    @property
    def n_joints(self) -> int: ...
    def read(
        self,
        theta_rad: _F64,
        q_rad: _F64,
        spring_torque_nm: _F64,
        current_a: _F64,
        noise: _F64,
    ) -> tuple[_F64, _F64, _F64, _F64]:
        """(motor rad, link rad, torque N·m, current A); ``noise``: (2, n) standard normals."""

class FtSensorCore:
    """``FtSensors.read``'s gather-and-add: ``sensordata[idx] + std * noise``."""

    def __init__(self, indices: npt.NDArray[np.intp], std: _F64) -> None: ...
    @property
    def n_sensors(self) -> int: ...
    def read(self, sensordata: _F64, noise: _F64) -> list[list[float]]:
        """``[[fx, fy, fz, tx, ty, tz], ...]`` (N, N·m); ``noise``: (n_sensors, 6)."""

# ==== END plant ====
