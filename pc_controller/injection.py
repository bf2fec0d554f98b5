"""Deliberate bad input from the PC (fault-injection schedule of a scenario)."""

from __future__ import annotations

import math

from bus.can.codec import FC_CMD_TORQUE, encode_command, frame_id
from bus.messages import CanFrame, Command, Mode
from pc_controller.config import InjectionConfig

# An id whose function code (0xD) no protocol table defines.
UNKNOWN_ID = frame_id(0xD, 1)


class Injector:
    """Turns the injection schedule into extra or replaced frames, tick by tick."""

    def __init__(self, injections: tuple[InjectionConfig, ...], period_ns: int) -> None:
        self.injections = injections
        self.period_ns = period_ns
        self.sent: dict[str, int] = {}

    def _fires(self, inj: InjectionConfig, t_ns: int) -> bool:
        at = round(inj.at_s * 1e9)
        return at <= t_ns < at + self.period_ns

    def silenced(self, node_id: int, t_ns: int) -> bool:
        """True while a ``silence`` injection suppresses this node's commands."""
        for inj in self.injections:
            if inj.kind == "silence" and inj.node_id == node_id:
                at = round(inj.at_s * 1e9)
                if at <= t_ns < at + round(inj.duration_s * 1e9):
                    return True
        return False

    def reenable_due(self, node_id: int, t_ns: int) -> bool:
        for inj in self.injections:
            if inj.node_id != node_id or inj.reenable_after_s is None:
                continue
            at = round((inj.at_s + inj.duration_s + inj.reenable_after_s) * 1e9)
            if at <= t_ns < at + self.period_ns:
                return True
        return False

    def extra_frames(self, t_ns: int, seq: int) -> list[CanFrame]:
        out: list[CanFrame] = []
        for inj in self.injections:
            if not self._fires(inj, t_ns):
                continue
            n = inj.node_id
            if inj.kind == "malformed":
                out.append(CanFrame(frame_id(FC_CMD_TORQUE, n), b"\x00\x01\x02", t_ns))
            elif inj.kind == "unknown_id":
                out.append(CanFrame(UNKNOWN_ID, bytes(8), t_ns))
            elif inj.kind == "nan_command":
                out.append(encode_command(Command(n, Mode.TORQUE, seq, math.nan, 0.0), t_ns))
            elif inj.kind == "out_of_range":
                out.append(encode_command(Command(n, Mode.TORQUE, seq, 1e6, 0.0), t_ns))
            else:
                continue
            self.sent[inj.kind] = self.sent.get(inj.kind, 0) + 1
        return out
