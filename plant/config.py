"""Plant configuration: actuator physics, sensors, the single-joint rig and its hand.

Values come from the robots' actuator files (``configs/robots/*_actuators.yaml``) through
``hil.config``; the YAML says where each number comes from. All quantities are SI; "output
side" means after the harmonic drive.
"""

from __future__ import annotations

from itertools import pairwise

from pydantic import Field, model_validator

from bus.config import Frozen


class ActuatorParams(Frozen):
    """One COMAN-like series-elastic actuator (ARCHITECTURE.md §6, paper eq. 1).

    Motor: ``L di/dt = v - R_m i - k_e N θ̇``; ``τ_mot = k_t N i`` (output side).
    Rotor: ``J_m N² θ̈ = τ_mot - τ_fric(θ̇) - τ_spring``; ``θ`` is the output-side motor angle.
    Spring: ``τ_spring = k_s (θ - q) + d_s (θ̇ - q̇)`` into the link joint ``q``.
    """

    gear_ratio: float = Field(100.0, gt=0, description="N, harmonic drive ratio")
    torque_constant_nm_a: float = Field(0.04, gt=0, description="k_t, N·m/A (motor side)")
    back_emf_v_s_rad: float = Field(0.04, gt=0, description="k_e, V·s/rad (motor side)")
    resistance_ohm: float = Field(2.0, gt=0, description="R_m, armature resistance")
    inductance_h: float = Field(5e-4, ge=0, description="L, armature inductance")
    rotor_inertia_kg_m2: float = Field(8e-6, gt=0, description="J_m, rotor + wave generator")
    coulomb_friction_nm: float = Field(0.8, ge=0, description="τ_co, output side")
    viscous_friction_nm_s_rad: float = Field(0.5, ge=0, description="τ_v, output side")
    stribeck_extra_nm: float = Field(0.0, ge=0, description="extra static friction at rest")
    stribeck_velocity_rad_s: float = Field(0.02, gt=0, description="Stribeck velocity")
    friction_smoothing_rad_s: float = Field(
        1e-6,
        gt=0,
        description="tanh width of sign(θ̇); numerical, far below one motor-encoder count per "
        "tick, so that a stuck rotor stays stuck instead of creeping",
    )
    spring_stiffness_nm_rad: float = Field(200.0, gt=0, description="k_s")
    spring_damping_nm_s_rad: float = Field(0.5, ge=0, description="d_s")
    supply_voltage_v: float = Field(24.0, gt=0, description="PWM saturates at ±supply")
    current_limit_a: float = Field(8.0, gt=0, description="driver current limit")
    torque_limit_nm: float = Field(30.0, gt=0, description="joint torque limit (boards, WBC)")


class SensorParams(Frozen):
    """Raw sensors of one joint. Noise is Gaussian, seeded per joint."""

    motor_encoder_counts_per_rev: int = Field(16384, gt=0, description="per motor revolution")
    link_encoder_counts_per_rev: int = Field(4096, gt=0, description="per link revolution")
    torque_resolution_nm: float = Field(0.02, gt=0)
    torque_noise_std_nm: float = Field(0.02, ge=0)
    current_resolution_a: float = Field(1e-3, gt=0)
    current_noise_std_a: float = Field(5e-3, ge=0)


class HandPhase(Frozen):
    """The "hand" holding the link (paper Fig. 4b–c): a spring-damper to a held position."""

    start_s: float = Field(ge=0)
    end_s: float = Field(gt=0)
    stiffness_nm_rad: float = Field(40.0, ge=0)
    damping_nm_s_rad: float = Field(1.0, ge=0)
    hold_position_rad: float | None = Field(
        None, description="None: hold where the link is when the hand closes"
    )

    @model_validator(mode="after")
    def _ends_after_start(self) -> HandPhase:
        if self.end_s <= self.start_s:
            raise ValueError(f"end_s ({self.end_s}) must be after start_s ({self.start_s})")
        return self


class RigConfig(Frozen):
    """Single-joint test rig: actuator, a link of adjustable load, optional clamp and hand."""

    link_mass_kg: float = Field(1.0, gt=0)
    link_length_m: float = Field(0.3, gt=0, description="distance joint → link CoM")
    link_inertia_kg_m2: float = Field(0.01, ge=0, description="about the CoM")
    gravity: bool = Field(False, description="False: joint axis vertical, no gravity torque")
    link_damping_nm_s_rad: float = Field(0.01, ge=0)
    clamped: bool = Field(
        False, description="True: the link is locked rigidly at the initial position (stall test)"
    )
    hand: tuple[HandPhase, ...] = ()

    @model_validator(mode="after")
    def _phases_in_order(self) -> RigConfig:
        for before, after in pairwise(self.hand):
            if after.start_s < before.end_s:
                raise ValueError(
                    f"hand phases must be sorted and not overlap: one ends at {before.end_s} s, "
                    f"the next starts at {after.start_s} s"
                )
        return self


class PlantConfig(Frozen):
    """What ``plant.SingleJointPlant.reset`` needs."""

    seed: int = 0
    physics_hz: float = 2000.0
    tick_hz: float = Field(1000.0, description="the plant's publish/lockstep rate")
    joint_names: tuple[str, ...] = ("joint",)
    actuator: ActuatorParams = Field(default_factory=ActuatorParams)
    sensors: SensorParams = Field(default_factory=SensorParams)
    rig: RigConfig = Field(default_factory=RigConfig)
    initial_position_rad: float = 0.0


class MagneticDisturbance(Frozen):
    """A yaw error the magnetometer fusion picks up near iron or motors (rad), ramped in/out."""

    start_s: float = Field(ge=0)
    end_s: float = Field(gt=0)
    yaw_offset_rad: float
    ramp_s: float = Field(0.2, ge=0)


class ImuParams(Frozen):
    """IMU on the waist (ARCHITECTURE.md §6): slower rate, good roll/pitch, drifting yaw."""

    rate_hz: float = Field(200.0, gt=0)
    gyro_noise_std_rad_s: float = Field(0.005, ge=0)
    gyro_bias_walk_rad_s_sqrt_s: float = Field(2e-4, ge=0, description="bias random walk")
    accel_noise_std_m_s2: float = Field(0.05, ge=0)
    roll_pitch_noise_std_rad: float = Field(0.002, ge=0)
    yaw_drift_rad_s: float = Field(0.01, description="constant yaw drift of the fusion")
    yaw_noise_std_rad: float = Field(0.005, ge=0)
    magnetic: tuple[MagneticDisturbance, ...] = ()
