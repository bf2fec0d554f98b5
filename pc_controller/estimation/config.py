"""Configuration of the base-state estimators of the paper's §III.

Weights are the paper's ``Q`` matrices: fixed, tuned, read as inverse variances of each
equation's error (eq. 8 and 12: "if we consider Q to be the inverse of the error's covariance
... the optimization becomes equivalent to Kalman filtering"). Each is diagonal, given per axis.
Their ratios are what matters; the comments say which ratio sets which time constant.
"""

from __future__ import annotations

from pydantic import Field, model_validator

from bus.config import Frozen

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]


class ContactConfig(Frozen):
    """One contact that can carry the robot: a foot sole with a 6-axis F/T sensor above it.

    The contact frame {c} (paper Fig. 3) is the geometric centre of the sole's contact
    rectangle: ``sole_frame`` translated by ``centre_in_sole_m`` (in the sole frame), axes of
    the sole frame (z = outward sole normal, pointing up into the foot). The CoP is kept in
    the rectangle ``|x| <= half_length_m``, ``|y| <= half_width_m`` of {c}. A hand tip can be
    modelled as a near-point contact with a tiny rectangle.
    """

    name: str = Field(pattern=r"^[a-z][a-z0-9_]*$")
    sole_frame: str = Field(description="Pinocchio frame on the sole surface, e.g. l_sole")
    sensor_frame: str = Field(description="F/T sensor frame {s}, e.g. l_ankle")
    body_below_sensor: str = Field(
        description="the rigid body under the sensor whose weight the sensor does not see "
        "(eq. 5's M_sh, x_sh), e.g. LFoot"
    )
    centre_in_sole_m: Vec3 = Field(
        (0.03, 0.0, 0.0), description="geometric centre {c} of the contact rectangle in sole frame"
    )
    half_length_m: float = Field(0.10, ge=1e-4, description="rectangle half-size along x of {c}")
    half_width_m: float = Field(0.05, ge=1e-4, description="rectangle half-size along y of {c}")


def _coman_feet() -> tuple[ContactConfig, ...]:
    return (
        ContactConfig(
            name="left_foot", sole_frame="l_sole", sensor_frame="l_ankle", body_below_sensor="LFoot"
        ),
        ContactConfig(
            name="right_foot",
            sole_frame="r_sole",
            sensor_frame="r_ankle",
            body_below_sensor="RFoot",
        ),
    )


class ContactDetectionConfig(Frozen):
    """Contact weight from the measured normal force (the paper disables a contact by setting
    its costs to zero). weight = schedule × clip((f_n − off) / (full − off), 0, 1), f_n the
    ground's normal push on the sole (N), from eq. 5's force balance."""

    force_off_n: float = Field(15.0, ge=0, description="at or below: contact disabled (weight 0)")
    force_full_n: float = Field(40.0, gt=0, description="at or above: full weight 1")

    @model_validator(mode="after")
    def _ordered(self) -> ContactDetectionConfig:
        if self.force_full_n <= self.force_off_n:
            raise ValueError(
                f"force_full_n ({self.force_full_n}) must exceed force_off_n ({self.force_off_n})"
            )
        return self


class Stage1Weights(Frozen):
    """Costs of the velocity QP, eq. 8 (units: 1 / (equation unit)²).

    With one contact the base velocity is a blend of the kinematic velocity (eq. 6) and the
    IMU-integrated one (eq. 7) with time constant τ ≈ Δt · q_velocity_ref / q_kinematic_slack
    (≈ 20 ms at 1 kHz with these defaults; halved with two feet)."""

    q_kinematic_slack: Vec3 = Field(
        (1e3, 1e3, 1e3),
        description="δ of eq. 6 (m/s)⁻²: σ ≈ 3 cm/s, differentiated encoders through the leg",
    )
    q_cop_moment: Vec2 = Field(
        (1e3, 1e3),
        description="tangential m_CoP of eq. 5 (N·m)⁻²: σ ≈ 3 cm·N·m of F/T torque noise; the "
        "normal component has zero cost (paper: large tangential, zero z)",
    )
    q_velocity_ref: Vec3 = Field(
        (2e4, 2e4, 2e4),
        description="ẏ − ẏ_ref of eq. 7 (m/s)⁻²: the IMU integration over one tick, σ ≈ 7 mm/s",
    )
    q_cop_regularisation: float = Field(
        1e-3,
        gt=0,
        description="tiny pull of each CoP to its previous value (m⁻²) so a disabled contact "
        "(zero costs) keeps the QP strictly convex; negligible against the other terms",
    )
    skip_solver_when_inactive: bool = Field(
        True,
        description="return the closed-form unconstrained minimiser without calling piqp when "
        "it already satisfies every box (then it is the QP's exact optimum, by convexity); "
        "False: piqp solves the QP every tick",
    )


class Stage2Weights(Frozen):
    """Costs of the position/yaw problem, eq. 12 (per axis of world; 1 / m² and 1 / rad²).

    Position: blend of the CoP chains (eq. 10) and the integrated velocity (eq. 11) with time
    constant τ ≈ Δt · q_integration / q_cop_chain (≈ 30 ms at 1 kHz per contact)."""

    q_cop_chain: Vec3 = Field(
        (1e6, 1e6, 1e6), description="δ of eq. 10 (m⁻²): σ ≈ 1 mm, kinematic model error"
    )
    q_integration: Vec3 = Field(
        (3e7, 3e7, 3e7), description="eq. 11 (m⁻²): one tick of integrated velocity, σ ≈ 0.2 mm"
    )
    q_yaw_rate: float = Field(
        4e8,
        gt=0,
        description="Q_φ of eq. 12, the cost 1 − cos(Δφ_ref − Δφ) ≈ ½(Δφ_ref − Δφ)²: trust in "
        "one tick of gyro yaw rate against the yaw the CoP chains imply (rad⁻²). The chains "
        "pull the yaw with stiffness k ≈ Σ q_cop_chain |u_xy|² (≈ 2e4 for two feet ~10 cm "
        "from the base), so the yaw follows the gyro with time constant ≈ Δt Q_φ / (2k): "
        "≈ 10 s at 1 kHz on two feet, 20 s on one. Long enough that a foot turning or tilting "
        "under the chain does not drag the yaw along, short enough to bound the gyro-bias "
        "drift (a 2e-4 rad/s/√s walk: a few mrad). Measured on the closed loop, 10 s, seed 1: "
        "yaw RMS 3.1 mrad in yaw_1hz (kinematic 3.8), 3.2 on one foot; at 2e4 (one tick) the "
        "yaw carried the CoP noise (1 mm over a 0.2 m stance is 5 mrad) and the chains' "
        "error: 19 and 56 mrad (then with creeping feet)",
    )
    newton_iterations: int = Field(
        4, ge=1, le=20, description="at most this many Newton steps on Δφ_z per tick"
    )


class EstimatorConfig(Frozen):
    """What ``KinematicEstimator.reset`` and ``StagedEstimator.reset`` need."""

    contacts: tuple[ContactConfig, ...] = Field(default_factory=_coman_feet, min_length=1)
    detection: ContactDetectionConfig = Field(default_factory=ContactDetectionConfig)
    stage1: Stage1Weights = Field(default_factory=Stage1Weights)
    stage2: Stage2Weights = Field(default_factory=Stage2Weights)
    gravity_m_s2: float = Field(9.81, gt=0, description="|g|; world z is up, g = (0, 0, −|g|)")
    imu_frame: str = Field("imu", description="accelerometer location (for the lever arm)")
    imu_lever_arm: bool = Field(
        True,
        description="remove the lever-arm terms ω̇×r + ω×(ω×r) of the accelerometer's offset r "
        "from the base origin (ω̇ from differencing consecutive gyro samples)",
    )
    imu_timeout_s: float = Field(
        0.05,
        gt=0,
        description="IMU sample older than this: the IMU is considered lost; ẏ_ref holds the "
        "previous velocity and roll/pitch come from the contact chains",
    )
    velocity_limit_m_s: float = Field(
        20.0, gt=0, description="box on ẏ in the QP (a guard, never active in normal use)"
    )

    @model_validator(mode="after")
    def _unique_names(self) -> EstimatorConfig:
        names = [c.name for c in self.contacts]
        if len(set(names)) != len(names):
            raise ValueError(f"contact names must be unique, got {names}")
        return self
