"""Where each trace signal goes in a recording: entity paths of the time series.

Per joint, grouped by limb (the joint's CAN bus) and by quantity, so that a panel shows one
limb's torques: ``joints/<bus>/<joint>/tau/{ref,spring,sensor,board}``,
``.../position/{link,measured,motor,ref}``, ``.../current/{true,board}``,
``.../voltage/{applied,command,board,pc_command}``; anything else of a joint
``joints/<bus>/<joint>/<node>/<signal>``. The body: ``body/true/{base,com}/...``,
``contacts/true/...`` (the plant's), ``estimator/<name>/...`` (each estimator's raw outputs;
the sink adds ``estimator/<name>/error/...``), ``reference/...``, ``wbc/...``,
``controller/...`` (the PC's other counters and fault bits), ``bus/<bus>/...`` (the CAN link
model) and ``bus/<bus>/host/...`` (the board host). Whatever else stays
``signals/<signal>``.
"""

from __future__ import annotations

import fnmatch
import re
from collections.abc import Callable, Mapping, Sequence
from typing import Any

BODY_SIGNALS = (
    "plant/base/*", "plant/com/*", "plant/contact/*", "plant/push_active",
    "plant/*/spring_torque_nm", "plant/*/link_position_rad", "plant/*/voltage_v",
    "plant/*/current_a", "pc/est/*", "pc/ref/*", "pc/wbc/*", "pc/faults",
    "pc/*/tau_ref_nm", "pc/*/position_rad", "can/*/bus_load*", "can/*/late_frames",
    "can/*/deadline_misses", "can/*/frames_lost", "can/*/frames_duplicated",
    "can/*/frames_reordered",
)  # fmt: skip
"""What a whole-body recording plots (the trace has ~1000 signals per tick): true and
estimated base and CoM, references, contacts (true and planned), per-joint torque (reference
and spring), link angle (true and measured), voltage and current, bus load, late frames,
deadline misses and faults. Board states and fault bits go to the event log instead."""

JOINT_QUANTITIES: Mapping[tuple[str, str], str] = {
    ("pc", "tau_ref_nm"): "tau/ref",
    ("board", "tau_ref_nm"): "tau/board_ref",
    ("plant", "spring_torque_nm"): "tau/spring",
    ("plant", "measured_torque_nm"): "tau/sensor",
    ("board", "torque_nm"): "tau/board",
    ("plant", "link_position_rad"): "position/link",
    ("pc", "position_rad"): "position/measured",
    ("plant", "motor_position_rad"): "position/motor",
    ("pc", "q_ref_rad"): "position/ref",
    ("plant", "current_a"): "current/true",
    ("board", "current_a"): "current/board",
    ("plant", "voltage_v"): "voltage/applied",
    ("plant", "voltage_cmd_v"): "voltage/command",
    ("board", "voltage_v"): "voltage/board",
    ("pc", "voltage_cmd_v"): "voltage/pc_command",
}
"""``(node, signal)`` of a per-joint trace signal ``<node>/<joint>/<signal>`` → its place
under ``joints/<bus>/<joint>/``."""

PREFIXES = (
    ("plant/base/", "body/true/base/"),
    ("plant/com/", "body/true/com/"),
    ("plant/contact/", "contacts/true/"),
    ("pc/est/", "estimator/"),
    ("pc/ref/", "reference/"),
    ("pc/wbc/", "wbc/"),
    ("pc/", "controller/"),
    ("plant/", "body/true/"),
    ("can/", "bus/"),
)
"""Non-joint signals: trace prefix → entity prefix (first match)."""


class ScalarLayout:
    """The entity path of every trace signal, for one robot (``limbs``: bus → its joints)."""

    def __init__(self, limbs: Mapping[str, Sequence[str]]) -> None:
        self.limbs = {b: tuple(js) for b, js in limbs.items()}
        self.bus_of = {j: b for b, js in self.limbs.items() for j in js}

    def path(self, signal: str) -> str:
        """``signal``'s entity path (see the module doc); total: every name has one."""
        parts = signal.strip("/").split("/")
        if len(parts) == 3 and parts[1] in self.bus_of and parts[0] in ("plant", "pc", "board"):
            node, joint, name = parts
            sub = JOINT_QUANTITIES.get((node, name), f"{node}/{name}")
            return f"joints/{self.bus_of[joint]}/{joint}/{sub}"
        if len(parts) == 3 and parts[0] == "boardhost":
            return f"bus/{parts[1]}/host/{parts[2]}"
        for old, new in PREFIXES:
            if signal.startswith(old):
                return new + signal[len(old) :]
        return "signals/" + signal.strip("/")

    def joint_path(self, joint: str) -> str:
        return f"joints/{self.bus_of[joint]}/{joint}"


def limbs_of(scenario: Any) -> dict[str, tuple[str, ...]]:
    """Bus → its joints, from a :class:`hil.config.Scenario`."""
    return {b: tuple(joints) for b, (_, joints) in scenario.buses.items()}


def select_signals(patterns: Sequence[str]) -> Callable[[Sequence[str]], list[str]]:
    """A selector keeping the signals matching any of the shell-style ``patterns``."""

    match = re.compile("|".join(f"(?:{fnmatch.translate(p)})" for p in patterns)).match

    def select(names: Sequence[str]) -> list[str]:
        return [n for n in names if match(n)]

    return select


def telemetry_selection(scenario: object) -> Callable[[Sequence[str]], list[str]] | None:
    """The whole body plots :data:`BODY_SIGNALS`; the single joint plots everything."""
    if getattr(getattr(scenario, "pc", None), "controller", "") == "whole_body":
        return select_signals(BODY_SIGNALS)
    return None


def entity_path(signal: str) -> str:
    """``board/joint/voltage_v`` → ``signals/board/joint/voltage_v`` (no robot layout)."""
    return "signals/" + signal.strip("/")
