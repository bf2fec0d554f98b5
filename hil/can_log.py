"""CAN captures as users of real buses keep them: one file per bus, written by python-can's own
writers, so that ``candump``-style tools, ``python -m can.player``, ``can.LogReader`` and
cantools (with ``bus/can/protocol/humanoid_hil.dbc``) read them back.

A capture sits at the board host's end of its bus: every frame the host received (the PC's
commands, after the PC link and the wire model, ``is_rx=True``) and every frame it sent (its
STATUS, ``is_rx=False``), in tick order, received frames first. Timestamps, s: the simulated
time of the tick that consumed or emitted the frame (``clock="sim"``, lockstep) or the wall
clock when it was recorded (``clock="wall"``, real time).

Formats (the file suffix picks python-can's writer): ``log`` (candump/can-utils), ``asc``
(Vector ASCII), ``blf`` (Vector binary). Nothing is dropped: the writer is synchronous.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import can

from bus.errors import ConfigError
from bus.messages import CanFrame

CaptureFormat = Literal["log", "asc", "blf"]
FORMATS: tuple[CaptureFormat, ...] = ("log", "asc", "blf")
CaptureClock = Literal["sim", "wall"]


def capture_path(folder: Path, bus: str, fmt: CaptureFormat) -> Path:
    """Where the capture of ``bus`` goes: ``FOLDER/<bus>.<fmt>``."""
    if fmt not in FORMATS:
        raise ConfigError(f"CAN capture format must be one of {FORMATS}, got {fmt!r}")
    return folder / f"{bus}.{fmt}"


class CanCapture:
    """The traffic of one bus at its board host, written to ``path`` (see the module doc)."""

    def __init__(self, path: Path, channel: str, clock: CaptureClock = "sim") -> None:
        if clock not in ("sim", "wall"):
            raise ConfigError(f"CAN capture clock must be 'sim' or 'wall', got {clock!r}")
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path, self.channel, self.clock = path, channel, clock
        self.frames = 0
        self._writer = can.Logger(str(path))

    def record(self, t_ns: int, received: Sequence[CanFrame], sent: Sequence[CanFrame]) -> None:
        """The frames of one tick at simulated time ``t_ns``."""
        stamp = time.time() if self.clock == "wall" else t_ns * 1e-9
        write = self._writer.on_message_received
        for frames, rx in ((received, True), (sent, False)):
            for f in frames:
                write(
                    can.Message(
                        timestamp=stamp,
                        arbitration_id=f.arbitration_id,
                        is_extended_id=False,
                        data=f.data,
                        is_fd=f.is_fd,
                        bitrate_switch=f.is_fd,
                        is_rx=rx,
                        channel=self.channel,
                    )
                )
        self.frames += len(received) + len(sent)

    def close(self) -> None:
        """Flush and close the file (the BLF writer writes its header here)."""
        self._writer.stop()


def open_capture(scenario: Any, bus: str) -> CanCapture | None:
    """The capture of ``bus`` the scenario's ``can_log`` asks for (None: no capture)."""
    log = scenario.can_log
    if log is None:
        return None
    clock: CaptureClock = "wall" if scenario.clock == "realtime" else "sim"
    return CanCapture(capture_path(Path(log.folder), bus, log.format), bus, clock)


__all__ = [
    "FORMATS",
    "CanCapture",
    "CaptureClock",
    "CaptureFormat",
    "capture_path",
    "open_capture",
]
