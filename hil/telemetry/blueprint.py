"""The viewer layout sent with every recording (a Rerun blueprint).

Whole body: the 3D view large on the left; on the right a tab per limb with its joints'
τ_ref vs spring torque, the estimators' errors beside the bus load and timing (late frames,
deadline misses, QP failures, the PC's wall times), and the fault and event log. The single
joint: link angle, τ_ref vs τ, voltage and current, bus load, with the rig in 3D and the
log beside them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import rerun.blueprint as rrb

from hil.telemetry.config import TIMELINE

EYE = rrb.EyeControls3D(
    kind=rrb.Eye3DKind.Orbital,
    position=(1.5, -1.3, 1.0),
    look_target=(0.0, 0.0, 0.4),
    eye_up=(0, 0, 1),
)
"""Looking at a standing humanoid (~0.9 m tall) from the front right, z up."""


def _log() -> rrb.TextLogView:
    return rrb.TextLogView(name="faults and events", origin="/log")


def _panels() -> list[rrb.BlueprintPart]:
    return [
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=TIMELINE),
    ]


def body_blueprint(
    limbs: Mapping[str, Sequence[str]], estimators: Sequence[str], timings: bool
) -> rrb.Blueprint:
    """The whole body's layout (``limbs``: bus → joints; ``estimators``: those with errors)."""
    torques = rrb.Tabs(
        *(
            rrb.TimeSeriesView(
                name=f"{limb}: τ_ref vs τ spring (N·m)",
                origin="/joints",
                contents=[f"+ /joints/{limb}/{j}/tau/**" for j in joints],
            )
            for limb, joints in limbs.items()
        ),
        name="joint torques",
    )
    estimator = rrb.TimeSeriesView(
        name="estimator errors (m, rad)",
        origin="/estimator",
        contents=[f"+ /estimator/{e}/error/**" for e in estimators] or ["+ /estimator/**"],
    )
    bus = rrb.TimeSeriesView(
        name="bus load",
        origin="/bus",
        contents=[f"+ /bus/{b}/bus_load" for b in limbs],
    )
    timing = rrb.TimeSeriesView(
        name="late frames, deadline misses, QP failures, PC wall time (ms)",
        origin="/",
        contents=[
            *(f"+ /bus/{b}/{k}" for b in limbs for k in ("late_frames", "deadline_misses")),
            "+ /wbc/qp_failures",
            *(["+ /timing/**"] if timings else []),
        ],
    )
    right = rrb.Vertical(
        torques,
        rrb.Horizontal(estimator, rrb.Tabs(bus, timing, name="bus and timing")),
        _log(),
        row_shares=[2, 2, 1],
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="robot (ghost: estimate)", origin="/world", eye_controls=EYE),
            right,
            column_shares=[3, 2],
        ),
        *_panels(),
    )


def joint_blueprint(bus: str, joint: str, has_3d: bool) -> rrb.Blueprint:
    """The single joint's layout: one joint ``joint`` on CAN bus ``bus``."""
    j = f"/joints/{bus}/{joint}"
    plots = rrb.Vertical(
        rrb.TimeSeriesView(
            name="link angle (rad)",
            origin=j,
            contents=[f"+ {j}/position/link", f"+ {j}/position/ref", f"+ {j}/position/measured"],
        ),
        rrb.TimeSeriesView(name="τ_ref vs τ (N·m)", origin=j, contents=[f"+ {j}/tau/**"]),
        rrb.Horizontal(
            rrb.TimeSeriesView(name="voltage (V)", origin=j, contents=[f"+ {j}/voltage/**"]),
            rrb.TimeSeriesView(name="current (A)", origin=j, contents=[f"+ {j}/current/**"]),
        ),
        rrb.TimeSeriesView(
            name="bus load",
            origin=f"/bus/{bus}",
            contents=[f"+ /bus/{bus}/bus_load", f"+ /bus/{bus}/bus_load_max"],
        ),
    )
    side = [rrb.Spatial3DView(name="rig", origin="/world")] if has_3d else []
    return rrb.Blueprint(
        rrb.Horizontal(plots, rrb.Vertical(*side, _log()), column_shares=[3, 1]),
        *_panels(),
    )
