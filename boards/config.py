"""Board firmware configuration: the torque law, the model it inverts, limits, watchdog."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from bus.config import Frozen


class MotorModel(Frozen):
    """The controller's model of the actuator (paper eq. 1): identified or data-sheet values.

    Deliberately poorer than the plant: no inductance, no spring dynamics.
    ``J_m`` is the rotor inertia (motor side); eq. 1 uses ``J_m N²`` at the output.
    """

    gear_ratio: float = Field(100.0, gt=0)
    torque_constant_nm_a: float = Field(0.04, gt=0)
    back_emf_v_s_rad: float = Field(0.04, gt=0)
    resistance_ohm: float = Field(2.0, gt=0)
    rotor_inertia_kg_m2: float = Field(8e-6, gt=0)
    coulomb_friction_nm: float = Field(0.8, ge=0)
    viscous_friction_nm_s_rad: float = Field(0.5, ge=0)


TorqueLawName = Literal["pi", "ff", "ffp", "le_tien"]
"""The torque laws, declared once: a law's code on the wire (CONFIG ``torque_law``, the native
firmware's ``law``) is its index here (:data:`boards.params.LAW_CODES`); the Python
implementations register under these names (:data:`boards.torque_laws.LAWS` checks it)."""


class TorqueLawConfig(Frozen):
    """One of the four torque laws of ARCHITECTURE.md §7.

    * ``pi``: v = kp e + ki ∫e (baseline), e = τ_ref − τ.
    * ``ff``: eq. 2 with the previous-step friction estimate of eq. 3 (no P term).
    * ``ffp``: eq. 2–4 plus a proportional term kp e; the Coulomb part of the estimate is
      scaled by ``coulomb_factor`` (≈ 1, the paper's stabilising factor).
    * ``le_tien``: eq. 2 with the friction from the momentum observer of Le Tien et al. 2008
      (gain ``observer_gain_rad_s`` = L, the observer's bandwidth in rad/s), plus kp e.
    """

    law: TorqueLawName = "ffp"
    kp_v_per_nm: float = Field(0.0, ge=0)
    ki_v_per_nm_s: float = Field(0.0, ge=0)
    coulomb_factor: float = Field(0.95, ge=0, le=1.5)
    observer_gain_rad_s: float = Field(50.0, gt=0)
    velocity_filter_hz: float = Field(200.0, gt=0, description="1st-order LPF on θ̇ and θ̈")
    friction_estimate_limit_nm: float | None = Field(
        None,
        gt=0,
        description="ff/ffp: clamp eq. 3's Coulomb estimate to ±this (None: unclamped). Eq. 3 "
        "attributes every model error to friction; when the driver limits the current (not in "
        "eq. 1) the estimate runs away and feeds the saturation that caused it",
    )
    model: MotorModel = Field(default_factory=MotorModel)


class BoardConfig(Frozen):
    """One motor board: node id on its bus, the joint it drives, limits and loops."""

    node_id: int = Field(ge=1, le=8)
    joint_index: int = Field(0, ge=0, description="index into the plant's joint order")
    joint_name: str = "joint"
    torque_law: TorqueLawConfig = Field(default_factory=TorqueLawConfig)
    watchdog_timeout_ms: float = Field(20.0, gt=0)
    torque_limit_nm: float = Field(30.0, gt=0)
    voltage_limit_v: float = Field(24.0, gt=0)
    accel_limit_rad_s2: float = Field(3000.0, gt=0)
    position_min_rad: float = -3.0
    position_max_rad: float = 3.0
    current_limit_a: float = Field(
        9.0,
        gt=0,
        description="OVERCURRENT fault above this sensed current; above the plant driver's "
        "8 A limit (plus sense noise), so it trips on a current the driver failed to limit",
    )
    position_kp_v_per_rad: float = Field(400.0, ge=0, description="POSITION mode PD")
    position_kd_v_s_per_rad: float = Field(4.0, ge=0)
    damping_v_s_per_rad: float = Field(4.0, ge=0, description="DAMPING mode: v = -kd θ̇")


class BoardHostConfig(Frozen):
    """The boards on one CAN bus (or a group of them), stepped together at ``tick_hz``.

    ``foreign_node_ids``: node ids on the same bus that another host drives; frames addressed
    to them are ignored (counted as foreign), not flagged as UNKNOWN_ID.
    """

    seed: int = 0
    bus: str = "rig"
    fd: bool = True
    tick_hz: float = 1000.0
    n_joints: int = Field(1, ge=1, description="length of the plant's joint tuples")
    boards: tuple[BoardConfig, ...] = Field(min_length=1)
    foreign_node_ids: tuple[int, ...] = ()

    @model_validator(mode="after")
    def _consistent(self) -> BoardHostConfig:
        nodes = [b.node_id for b in self.boards]
        joints = [b.joint_index for b in self.boards]
        if len(set(nodes)) != len(nodes):
            raise ValueError(f"boards: node ids must be unique on a bus, got {nodes}")
        if len(set(joints)) != len(joints):
            raise ValueError(f"boards: each joint index may have one board, got {joints}")
        if max(joints) >= self.n_joints:
            raise ValueError(f"boards: joint_index {max(joints)} >= n_joints {self.n_joints}")
        if set(nodes) & set(self.foreign_node_ids):
            raise ValueError("foreign_node_ids must not contain this host's own node ids")
        return self
