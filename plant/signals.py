"""The plant's trace signals: their names and order, the same rule for every robot.

Per joint, ``plant/<joint>/<signal>``, joint by joint in the model's joint order, the signals
of :data:`JOINT_SIGNALS` a plant has, in that order: :data:`BASIC_JOINT_SIGNALS` always, the
:data:`DETAIL_JOINT_SIGNALS` with ``PlantConfig.detailed_signals``, the
:data:`HAND_SIGNALS` on the joint a hand holds. Then the robot's: the floating base's pose
and CoM (:data:`BASE_SIGNALS`); with a contact report, each foot's floor contact flag
``plant/contact/<foot>`` (1.0 touching), ``plant/contact/other_bodies_count`` and
``plant/contact/support_normal_force_n`` (the total normal force between the robot and the
world's geoms other than the floor, N); always ``plant/push_active`` and the total
``plant/nan_voltage_count``; last, with a contact report, per foot its true CoP on the floor
in world coordinates, ``plant/contact/<foot>/cop_{x,y,z}_m`` (the floor contact points
weighted by their normal forces; NaN while the foot does not touch), then per foot the total
normal force of the floor on it, ``plant/contact/<foot>/normal_force_n`` (N, 0 in the air).
"""

from __future__ import annotations

from collections.abc import Sequence

JOINT_SIGNALS = (
    "motor_position_rad",
    "motor_velocity_rad_s",
    "link_position_rad",
    "link_velocity_rad_s",
    "spring_torque_nm",
    "current_a",
    "voltage_v",
    "voltage_cmd_v",
    "motor_torque_nm",
    "friction_nm",
    "hand_torque_nm",
    "hand_active",
    "nan_voltage_count",
    "measured_motor_position_rad",
    "measured_link_position_rad",
    "measured_torque_nm",
    "measured_current_a",
)
"""Every per-joint signal, in trace order."""

DETAIL_JOINT_SIGNALS = (
    "motor_torque_nm",
    "friction_nm",
    "measured_motor_position_rad",
    "measured_link_position_rad",
    "measured_current_a",
)
HAND_SIGNALS = ("hand_torque_nm", "hand_active")
BASIC_JOINT_SIGNALS = tuple(
    s for s in JOINT_SIGNALS if s not in DETAIL_JOINT_SIGNALS and s not in HAND_SIGNALS
)

BASE_SIGNALS = (
    "plant/base/position_x_m",
    "plant/base/position_y_m",
    "plant/base/position_z_m",
    "plant/base/orientation_w",
    "plant/base/orientation_x",
    "plant/base/orientation_y",
    "plant/base/orientation_z",
    "plant/com/position_x_m",
    "plant/com/position_y_m",
    "plant/com/position_z_m",
)
ROBOT_SIGNALS = ("plant/push_active", "plant/nan_voltage_count")


def joint_rows(detailed: bool) -> tuple[str, ...]:
    """The per-joint signals every joint has (all but the hand's), in trace order."""
    return tuple(
        s
        for s in JOINT_SIGNALS
        if s not in HAND_SIGNALS and (detailed or s not in DETAIL_JOINT_SIGNALS)
    )


def hand_offset(detailed: bool) -> int:
    """Where the hand's signals go in its joint's block: after this many of :func:`joint_rows`."""
    before = JOINT_SIGNALS[: JOINT_SIGNALS.index(HAND_SIGNALS[0])]
    return sum(1 for s in joint_rows(detailed) if s in before)


def signal_names(
    joints: Sequence[str],
    *,
    detailed: bool,
    hand_joint: str | None,
    floating: bool,
    feet: Sequence[str] | None,
) -> tuple[str, ...]:
    """Every plant signal, in trace order (see the module doc). ``feet``: the contact
    report's foot bodies, None without a contact report."""
    rows = joint_rows(detailed)
    at = hand_offset(detailed)
    keys: list[str] = []
    for j in joints:
        block = [f"plant/{j}/{s}" for s in rows]
        if j == hand_joint:
            block[at:at] = [f"plant/{j}/{s}" for s in HAND_SIGNALS]
        keys += block
    if floating:
        keys += BASE_SIGNALS
    if feet is not None:
        keys += [f"plant/contact/{f}" for f in feet]
        keys += ["plant/contact/other_bodies_count", "plant/contact/support_normal_force_n"]
    keys += ROBOT_SIGNALS
    if feet is not None:
        keys += [f"plant/contact/{f}/cop_{a}_m" for f in feet for a in "xyz"]
        keys += [f"plant/contact/{f}/normal_force_n" for f in feet]
    return tuple(keys)
