"""Type stubs of the native module ``hw_native`` (``native/src/``); maturin ships this file in
the wheel. Keep it in step with the ``#[pyfunction]``/``#[pymethods]`` signatures."""

from collections.abc import Sequence
from typing import Any

def version() -> str:
    """The crate version of the build."""

# ----------------------------------------------------------------- codecs (codec.rs)

def codec_messages() -> list[tuple[str, int, int, bool, list[tuple[str, float, int, bool, bool]]]]:
    """Every frame id the native codecs know: ``(name, frame_id, length, is_fd, signals)``,
    signals ``(name, scale, bits, signed, is_float)`` in byte order."""

def pack_values(frame_id: int, values: Sequence[float]) -> bytes:
    """One frame from its signals' physical values in byte order (``pack_values_<n>`` of
    ``bus.codec_generated``); ValueError/OverflowError where the Python codec raises."""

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
