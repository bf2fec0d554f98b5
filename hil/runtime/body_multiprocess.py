"""The whole-body robot in the multi-process lockstep runtime.

The supervisor and the lockstep are those of :mod:`hil.runtime.multiprocess` (it dispatches
on ``scenario.kind``); the node processes are built in :mod:`hil.runtime.body_node_main`.
The trace has the node order of the in-process runtime (``plant``, ``boards/<bus>`` sorted,
``pc``) and the same bytes, so the same ``trace_sha256``.

Processes: ``plant``, ``boards`` (the five board hosts in one OS process, each still its own
component with its own CAN endpoint and trace stream) and ``pc`` by default; with
``group_boards=False`` one process per board host (seven in all). On the 2-core machine
this was built on, the PC's tick (several ms: estimators and the WBC QP) is the critical
path and plant + board hosts share the other core; five board processes instead of one
each pay their own Zenoh overhead (≈1 ms of CPU per host per tick against ≈0.3 ms of work)
and add wake-ups to every tick: measured 18 ms/tick against 6 ms/tick grouped (0.2 s of
stance, same load), with the same trace_sha256.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from hil.runtime.result import RunResult
from hil.telemetry import RerunMode

if TYPE_CHECKING:
    from hil.body_scenario import BodyScenario

BOARDS_GROUP = "boards"
"""The role of the process that runs every board host."""


def body_node_names(scenario: BodyScenario) -> list[str]:
    """The trace node order, the in-process runtime's own (one definition)."""
    from hil.runtime.body_inprocess import body_node_names as names

    return names(scenario)


def body_process_roles(scenario: BodyScenario, group_boards: bool = True) -> list[str]:
    """The ``node_main`` roles of the OS processes of a whole-body run."""
    if group_boards:
        return ["plant", BOARDS_GROUP, "pc"]
    return body_node_names(scenario)


def run_body_multiprocess(
    scenario: BodyScenario,
    *,
    out_dir: Path | None = None,
    rerun: RerunMode = "none",
    group_boards: bool = True,
) -> RunResult:
    """Run the whole-body ``scenario`` in the multi-process lockstep (see the module doc)."""
    from hil.runtime.multiprocess import run_multiprocess

    roles = body_process_roles(scenario, group_boards)
    return run_multiprocess(scenario, out_dir=out_dir, rerun=rerun, roles=roles)


__all__ = ["BOARDS_GROUP", "body_node_names", "body_process_roles", "run_body_multiprocess"]
