"""PC controller configuration for the single-joint bench."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from boards.config import TorqueLawConfig
from bus.config import Frozen


class TrajectoryConfig(Frozen):
    """Reference for the outer loop. ``sine``: q = offset + A sin(2πft); ``trapezoid``:
    ramps of ``ramp_s`` between ±A with plateaus of ``hold_s`` (smoothed, C²);
    ``torque_sine``: no outer loop, τ_ref = offset + A sin(2πft) directly (N·m);
    ``hold``: q = offset."""

    kind: Literal["sine", "trapezoid", "torque_sine", "hold"] = "sine"
    amplitude: float = Field(0.3, description="rad (position kinds) or N·m (torque_sine)")
    frequency_hz: float = Field(1.0, gt=0)
    offset: float = 0.0
    ramp_s: float = Field(0.5, gt=0)
    hold_s: float = Field(0.5, ge=0)
    start_s: float = Field(0.05, ge=0, description="reference starts after the boards enable")
    fade_in_s: float = Field(0.5, ge=0, description="amplitude ramps in over this time")
    torque_accel_model: Literal["none", "held_spring", "free_link"] = Field(
        "none",
        description="torque_sine only: the θ̈_ref sent with τ_ref. held_spring: the rotor must "
        "move τ̈_ref/k_s to wind a spring on a held link; free_link: τ_ref/I + τ̈_ref/k_s",
    )
    model_spring_stiffness_nm_rad: float = Field(200.0, gt=0, description="data-sheet k_s")
    model_link_inertia_kg_m2: float = Field(0.1, gt=0, description="link inertia about the axis")


class OuterPidConfig(Frozen):
    """High-level position PID of §V.A: τ_ref = I q̈_ref + kp e + ki ∫e + kd ė (+ gravity)."""

    kp_nm_rad: float = Field(20.0, ge=0)
    ki_nm_rad_s: float = Field(0.0, ge=0)
    kd_nm_s_rad: float = Field(1.0, ge=0)
    feedforward_inertia_kg_m2: float = Field(
        0.0, ge=0, description="link inertia about the joint for the inverse-dynamics term"
    )
    integral_limit_nm: float = Field(5.0, ge=0)
    torque_limit_nm: float = Field(25.0, gt=0)


class VoltagePdConfig(Frozen):
    """Low-gain PD producing voltage directly (VOLTAGE mode), for identification (§II.A)."""

    kp_v_rad: float = Field(30.0, ge=0)
    kd_v_s_rad: float = Field(1.0, ge=0)


class InjectionConfig(Frozen):
    """Bad input the PC sends on purpose, to exercise the boards' defences.

    ``malformed``: a command frame of the wrong length; ``unknown_id``: a frame whose id is in
    no protocol table; ``nan_command``: a TORQUE command with NaN; ``out_of_range``: a
    torque command above the board's limit; ``silence``: no commands for ``duration_s``
    (the watchdog must trip)."""

    at_s: float = Field(ge=0)
    kind: Literal["malformed", "unknown_id", "nan_command", "out_of_range", "silence"]
    duration_s: float = Field(0.0, ge=0)
    node_id: int = Field(1, ge=1, le=8)
    reenable_after_s: float | None = Field(
        None, description="send ENABLE(clear_faults) this long after the injection ends"
    )


class JointControlConfig(Frozen):
    node_id: int = Field(ge=1, le=8)
    joint_name: str = "joint"


class PcControllerConfig(Frozen):
    """What ``pc_controller.SingleJointController.reset`` needs.

    ``mode``: ``onboard`` sends TORQUE commands (the board closes the torque loop);
    ``pc_loop`` runs ``torque_law`` on the PC from STATUS frames and sends VOLTAGE commands;
    ``voltage_pd`` runs :class:`VoltagePdConfig` in VOLTAGE mode (identification).
    """

    seed: int = 0
    tick_hz: float = 1000.0
    bus: str = Field("rig", description="the CAN bus of the joints (frames in and out)")
    bus_fd: bool = True
    mode: Literal["onboard", "pc_loop", "voltage_pd"] = "onboard"
    joints: tuple[JointControlConfig, ...] = (JointControlConfig(node_id=1),)
    trajectory: TrajectoryConfig = Field(default_factory=TrajectoryConfig)
    outer_pid: OuterPidConfig = Field(default_factory=OuterPidConfig)
    voltage_pd: VoltagePdConfig = Field(default_factory=VoltagePdConfig)
    torque_law: TorqueLawConfig = Field(default_factory=TorqueLawConfig)
    voltage_limit_v: float = Field(24.0, gt=0)
    accel_feedforward: bool = Field(
        True, description="send θ̈_ref (the reference's acceleration) to the torque loop, as §V.A"
    )
    stale_after_ms: float = Field(
        5.0, gt=0, description="a joint with no STATUS this long is stale"
    )
    pc_loop_velocity_prediction: bool = Field(
        True,
        description="pc_loop: eq. 2's back-EMF term uses θ̇ predicted on θ̈_ref over the "
        "measured round trip (the age of the STATUS's voltage) plus the velocity filter's lag: "
        "the velocity while the voltage will act; off: the filtered STATUS θ̇, that much older",
    )
    injections: tuple[InjectionConfig, ...] = ()

    @model_validator(mode="after")
    def _unique_nodes(self) -> PcControllerConfig:
        ids = [j.node_id for j in self.joints]
        if len(set(ids)) != len(ids):
            raise ValueError(f"joint node ids must be unique, got {ids}")
        return self
