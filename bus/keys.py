"""Zenoh key expressions of the project (ARCHITECTURE.md §5), built in one place.

Pure string helpers: importing this module does not import zenoh. Every key lives under
``hil/<robot>/``; path segments are checked so that a bus or node name can never inject
``/``, partial wildcards or other key-expression syntax (a whole segment may be ``*`` or
``**``, to subscribe, e.g. ``ack(robot, "*")``).
"""

from __future__ import annotations

import re

from bus.errors import ConfigError

PREFIX = "hil"
_SEGMENT = re.compile(r"^[A-Za-z0-9_.\-]+$")


def _seg(kind: str, value: str) -> str:
    if value in ("*", "**"):  # a whole-segment wildcard, for subscriptions
        return value
    if not isinstance(value, str) or not _SEGMENT.match(value):
        raise ConfigError(
            f"{kind} {value!r} is not usable in a Zenoh key: use letters, digits, '_', '-' or '.'"
        )
    return value


def root(robot: str) -> str:
    """``hil/<robot>``."""
    return f"{PREFIX}/{_seg('robot', robot)}"


CAN_SIDES = ("pc", "boards")
"""The sides of a CAN bus, each publishing on a key of its own: the controller (the PC, or
an outside program) and the board hosts; the access control grants each key to one role."""


def can(robot: str, bus: str) -> str:
    """``hil/<robot>/can/<bus>``: the Zenoh CAN transport of one bus (its sides' keys and its
    nodes' liveliness tokens are under it)."""
    return f"{root(robot)}/can/{_seg('bus', bus)}"


def can_side(robot: str, bus: str, side: str) -> str:
    """``hil/<robot>/can/<bus>/<side>``: the frames one side of a bus publishes (``side`` one
    of :data:`CAN_SIDES`, or ``*``: every side, what each bus of the channel subscribes to)."""
    if side not in (*CAN_SIDES, "*"):
        raise ConfigError(f"CAN bus side {side!r}: use one of {', '.join(CAN_SIDES)}")
    return f"{can(robot, bus)}/{side}"


def can_node(robot: str, bus: str, node: str) -> str:
    """``hil/<robot>/can/<bus>/nodes/<node>``: liveliness token of a node on a bus."""
    return f"{can(robot, bus)}/nodes/{_seg('node', node)}"


def can_all(robot: str) -> str:
    """``hil/<robot>/can/*/*``: every side of every CAN bus of the robot (for a capture or a
    bridge)."""
    return f"{root(robot)}/can/*/*"


def plant_sensors(robot: str) -> str:
    """``hil/<robot>/plant/sensors``: raw sensor readings, plant → board hosts."""
    return f"{root(robot)}/plant/sensors"


def plant_voltages(robot: str) -> str:
    """``hil/<robot>/plant/voltages``: PWM voltages, board hosts → plant."""
    return f"{root(robot)}/plant/voltages"


def plant_voltages_bus(robot: str, bus: str) -> str:
    """``hil/<robot>/plant/voltages/<bus>``: the PWM voltages of one bus's board host → plant
    (the whole-body robot: one board host per bus)."""
    return f"{plant_voltages(robot)}/{_seg('bus', bus)}"


def imu(robot: str) -> str:
    return f"{root(robot)}/imu"


def ft(robot: str, name: str) -> str:
    """``hil/<robot>/ft/<name>``: one 6-axis force/torque sensor."""
    return f"{root(robot)}/ft/{_seg('sensor', name)}"


def estimate(robot: str) -> str:
    return f"{root(robot)}/estimate"


def wbc(robot: str) -> str:
    return f"{root(robot)}/wbc"


def clock(robot: str) -> str:
    """``hil/<robot>/clock``: the plant's tick announcements (the clock master)."""
    return f"{root(robot)}/clock"


def tick(robot: str) -> str:
    """``hil/<robot>/clock/tick``: in real time, the clock master's finished ticks (the
    nodes that are not the master tick on them)."""
    return f"{clock(robot)}/tick"


def ack(robot: str, node: str) -> str:
    """``hil/<robot>/ack/<node>``: one node's acknowledgement of a tick."""
    return f"{root(robot)}/ack/{_seg('node', node)}"


def ack_all(robot: str) -> str:
    """``hil/<robot>/ack/*``: every node's acknowledgements (what the clock master awaits)."""
    return f"{root(robot)}/ack/*"


def truth(robot: str, name: str) -> str:
    """``hil/<robot>/truth/<name>``: ground truth, for telemetry and scoring only."""
    return f"{root(robot)}/truth/{_seg('truth signal', name)}"


def truth_all(robot: str) -> str:
    """``hil/<robot>/truth/**``."""
    return f"{root(robot)}/truth/**"


def push(robot: str) -> str:
    """``hil/<robot>/push``: an external push, from a script or a person."""
    return f"{root(robot)}/push"


def last_segment(key: str) -> str:
    """The last path segment of a concrete key (e.g. the node of an ack key)."""
    return key.rsplit("/", 1)[-1]
