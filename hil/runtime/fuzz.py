"""Wire fuzzing (the scenario's ``faults.fuzz``): seeded frames that a correct receiver must
reject, added to what a node sends on each CAN bus, each tallied under the counter of the
receiver that must count it.

A frame a receiver must *accept* (a well-formed command in range) is a command, not noise —
its effect is the controller's business — so every fuzzed frame breaks one rule of the
protocol (:data:`bus.can.codec.CODECS`, the DBC):

towards the boards (after the PC's frames of the tick), per kind → the counter it must land in
    ``unknown_id``        an id in no protocol table        ``boardhost/<bus>/unknown_frames``
    ``wrong_length``      a board's command, ENABLE or CONFIG id with a length ≠ the DBC's
                                                            ``board/<joint>/rejected_length``
    ``broadcast_length``  ESTOP or SYNC with a wrong length  every board's ``rejected_length``
    ``bad_magic``         ESTOP with the wrong magic byte    every board's ``rejected_range``
    ``nan_command``       TORQUE/POSITION/VOLTAGE of NaN     ``board/<joint>/rejected_nan``
    ``out_of_range``      the same beyond the board's limit  ``board/<joint>/rejected_range``
    ``bit_flip``          one of the tick's real frames with one bit of its length flipped
                          (the frame cut or padded): ``rejected_length`` of its board
towards the PC (after the board host's STATUS), per kind
    ``unknown_id``        an id in no protocol table        ``pc/malformed_frames``
    ``wrong_length``      a STATUS id of this bus with a length ≠ 20  ``pc/malformed_frames``
    ``classic_status``    a classic STATUS_A/B half on a CAN FD bus   ``pc/malformed_frames``
    ``unknown_node``      a well-formed STATUS of a node on no board of this bus (a real
                          STATUS of the tick, re-addressed)           ``pc/unknown_nodes``
    ``bit_flip``          one of the tick's STATUS with one bit of its length flipped
                                                                      ``pc/malformed_frames``

``frames_per_tick`` frames per bus and direction per tick in ``[from_s, until_s)``, the kind
and its parameters drawn from ``rng_for(seed, "fuzz/<bus>/<direction>")``: the same seed
gives the same frames in every runtime. :meth:`WireFuzzer.tally` is what was injected, by
counter; the receivers' counters must equal it (``tests/integration/test_wire_fuzz.py``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

import numpy as np

from bus.can.codec import (
    CODECS,
    ESTOP_MAGIC,
    FC_CMD_POSITION,
    FC_CMD_TORQUE,
    FC_CMD_VOLTAGE,
    FC_CONFIG,
    FC_ENABLE,
    FC_ESTOP,
    FC_STATUS,
    FC_STATUS_A,
    FC_STATUS_B,
    FC_SYNC,
    decode_frame,
    encode_command,
    frame_id,
    split_id,
)
from bus.messages import CanFrame, Command, Mode
from bus.seeds import rng_for

Direction = Literal["to_boards", "to_pc"]
TO_BOARDS_KINDS = (
    "unknown_id", "wrong_length", "broadcast_length", "bad_magic", "nan_command",
    "out_of_range", "bit_flip",
)  # fmt: skip
TO_PC_KINDS = ("unknown_id", "wrong_length", "classic_status", "unknown_node", "bit_flip")
_FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
_COMMANDS = {
    FC_CMD_TORQUE: Mode.TORQUE,
    FC_CMD_POSITION: Mode.POSITION,
    FC_CMD_VOLTAGE: Mode.VOLTAGE,
}
_UNKNOWN_IDS = np.array(
    [
        i
        for i in range(0x800)
        if i not in CODECS and split_id(i)[0] not in (FC_STATUS, FC_STATUS_A, FC_STATUS_B)
    ]
)


def _flip_length(data: bytes, rng: np.random.Generator, fd: bool) -> bytes:
    """``data`` cut or zero-padded to its length with one bit flipped (a length the bus can
    carry, never the original)."""
    n = len(data)
    lengths = _FD_LENGTHS if fd else _FD_LENGTHS[:9]
    options = [m for m in lengths if m != n and bin(m ^ n).count("1") == 1] or [
        m for m in lengths if m != n
    ]
    m = options[int(rng.integers(len(options)))]
    return data[:m] + bytes(max(0, m - n))


def _beyond(frame: CanFrame, mode: Mode, cfg: Any) -> bool:
    """Whether the command ``frame`` decodes to a value beyond the board's limit (the
    encoding saturates: a value far beyond it may come back inside)."""
    value = decode_frame(frame.arbitration_id, frame.data).value  # type: ignore[union-attr]
    if mode == Mode.TORQUE:
        return bool(abs(value) > cfg.torque_limit_nm)
    if mode == Mode.VOLTAGE:
        return bool(abs(value) > cfg.voltage_limit_v)
    return bool(not cfg.position_min_rad <= value <= cfg.position_max_rad)


class WireFuzzer:
    """The fuzzed frames of one bus in one direction (see the module doc).

    :param boards: ``(joint name, node id, board config)`` of every board on the bus; the
        config gives the limits an ``out_of_range`` value must exceed
    """

    def __init__(
        self,
        config: Any,
        bus: str,
        direction: Direction,
        boards: Sequence[tuple[str, int, Any]],
        fd: bool,
        seed: int,
        period_ns: int,
    ) -> None:
        self.bus, self.direction, self.fd = bus, direction, fd
        self.boards = tuple(boards)
        self.per_tick = int(config.frames_per_tick)
        self.from_tick = round(config.from_s * 1e9 / period_ns)
        until = config.until_s
        self.until_tick = None if until is None else round(until * 1e9 / period_ns)
        kinds: tuple[str, ...] = TO_BOARDS_KINDS if direction == "to_boards" else TO_PC_KINDS
        self.kinds = kinds if fd else tuple(k for k in kinds if k != "classic_status")
        self._rng = rng_for(seed, f"fuzz/{bus}/{direction}")
        self._joint_of_node = {n: j for j, n, _ in self.boards}
        self._free_nodes = [n for n in range(1, 9) if n not in self._joint_of_node]
        self._counters = self._receiver_counters()
        self.tally: dict[str, int] = {}

    def active(self, k: int) -> bool:
        return k >= self.from_tick and (self.until_tick is None or k < self.until_tick)

    def frames(self, k: int, t_ns: int, sent: Sequence[CanFrame]) -> Sequence[CanFrame]:
        """``sent`` followed by this tick's fuzzed frames."""
        if not self.active(k) or not self.boards:
            return sent
        out = list(sent)
        for _ in range(self.per_tick):
            kind = self.kinds[int(self._rng.integers(len(self.kinds)))]
            made = (
                self._to_boards(kind, t_ns, sent)
                if self.direction == "to_boards"
                else self._to_pc(kind, t_ns, sent)
            )
            if made is not None:
                frame, counters = made
                out.append(frame)
                for c in counters:
                    self.tally[c] = self.tally.get(c, 0) + 1
        return out

    # ------------------------------------------------------------------ the kinds

    def _board(self) -> tuple[str, int, Any]:
        return self.boards[int(self._rng.integers(len(self.boards)))]

    def _every_board(self, signal: str) -> list[str]:
        return [f"board/{j}/{signal}" for j, _, _ in self.boards]

    def _to_boards(
        self, kind: str, t: int, sent: Sequence[CanFrame]
    ) -> tuple[CanFrame, list[str]] | None:
        rng, fd = self._rng, self.fd
        if kind == "unknown_id":
            aid = int(_UNKNOWN_IDS[int(rng.integers(len(_UNKNOWN_IDS)))])
            data = rng.bytes(int(rng.integers(9)))
            return CanFrame(aid, data, t, fd), [f"boardhost/{self.bus}/unknown_frames"]
        if kind in ("broadcast_length", "bad_magic"):
            fc = FC_ESTOP if kind == "bad_magic" or rng.random() < 0.5 else FC_SYNC
            aid = frame_id(fc, 0)
            if kind == "bad_magic":  # the magic with one bit flipped
                data = bytes([ESTOP_MAGIC ^ (1 << int(rng.integers(8)))])
                return CanFrame(aid, data, t, fd), self._every_board("rejected_range")
            data = _flip_length(bytes(CODECS[aid].length), rng, fd)
            return CanFrame(aid, data, t, fd), self._every_board("rejected_length")
        joint, node, cfg = self._board()
        if kind == "wrong_length":
            fc = (FC_CMD_TORQUE, FC_CMD_POSITION, FC_CMD_VOLTAGE, FC_ENABLE, FC_CONFIG)[
                int(rng.integers(5))
            ]
            aid = frame_id(fc, node)
            data = _flip_length(bytes(CODECS[aid].length), rng, fd)
            return CanFrame(aid, data, t, fd), [f"board/{joint}/rejected_length"]
        if kind == "bit_flip":
            of = self._joint_of_node
            mine = [f for f in sent if split_id(f.arbitration_id)[1] in of]
            if not mine:
                return None
            f = mine[int(rng.integers(len(mine)))]
            target = of[split_id(f.arbitration_id)[1]]
            data = _flip_length(bytes(f.data), rng, fd)
            return CanFrame(f.arbitration_id, data, t, fd), [f"board/{target}/rejected_length"]
        fc = (FC_CMD_TORQUE, FC_CMD_POSITION, FC_CMD_VOLTAGE)[int(rng.integers(3))]
        mode = _COMMANDS[fc]
        if kind == "nan_command":
            value, accel, counter = float("nan"), 0.0, "rejected_nan"
        else:
            sign = 1.0 if rng.random() < 0.5 else -1.0
            over = 1.5 + rng.random()
            if mode == Mode.TORQUE:
                value = sign * cfg.torque_limit_nm * over
            elif mode == Mode.VOLTAGE:
                value = sign * cfg.voltage_limit_v * over
            else:
                value = cfg.position_max_rad + over if sign > 0 else cfg.position_min_rad - over
            accel, counter = 0.0, "rejected_range"
        frame = encode_command(Command(node, mode, int(rng.integers(256)), value, accel), t)
        if counter == "rejected_range" and not _beyond(frame, mode, cfg):
            return None  # the encoding saturates inside the limit: not a fuzzed frame
        return CanFrame(frame.arbitration_id, frame.data, t, fd), [f"board/{joint}/{counter}"]

    def _to_pc(
        self, kind: str, t: int, sent: Sequence[CanFrame]
    ) -> tuple[CanFrame, list[str]] | None:
        rng, fd = self._rng, self.fd
        malformed = ["pc/malformed_frames"]
        if kind == "unknown_id":
            aid = int(_UNKNOWN_IDS[int(rng.integers(len(_UNKNOWN_IDS)))])
            return CanFrame(aid, rng.bytes(int(rng.integers(9))), t, fd), malformed
        if kind == "classic_status":
            _, node, _ = self._board()
            fc = FC_STATUS_A if rng.random() < 0.5 else FC_STATUS_B
            aid = frame_id(fc, node)
            return CanFrame(aid, rng.bytes(CODECS[aid].length), t, False), malformed
        status = [f for f in sent if split_id(f.arbitration_id)[0] == FC_STATUS]
        if kind == "wrong_length":
            _, node, _ = self._board()
            aid = frame_id(FC_STATUS, node)
            data = _flip_length(rng.bytes(CODECS[aid].length), rng, fd)
            return CanFrame(aid, data, t, fd), malformed
        if not status:
            return None
        f = status[int(rng.integers(len(status)))]
        if kind == "bit_flip":
            return CanFrame(
                f.arbitration_id, _flip_length(bytes(f.data), rng, fd), t, fd
            ), malformed
        if not self._free_nodes:
            return None
        node = self._free_nodes[int(rng.integers(len(self._free_nodes)))]
        return CanFrame(frame_id(FC_STATUS, node), bytes(f.data), t, fd), ["pc/unknown_nodes"]

    # ------------------------------------------------------------------ signals

    def counters(self) -> tuple[str, ...]:
        """Every receiver counter this fuzzer can feed, in a fixed order."""
        return self._counters

    def _receiver_counters(self) -> tuple[str, ...]:
        if self.direction == "to_pc":
            return ("pc/malformed_frames", "pc/unknown_nodes")
        out = [f"boardhost/{self.bus}/unknown_frames"]
        for j, _, _ in self.boards:
            out += [f"board/{j}/{s}" for s in ("rejected_length", "rejected_nan", "rejected_range")]
        return tuple(out)

    def signal_names(self) -> tuple[str, ...]:
        """``fuzz/<bus>/<direction>/<counter>``: how many frames were injected for each
        receiver counter (its ``/`` written ``.``)."""
        return tuple(
            f"fuzz/{self.bus}/{self.direction}/{c.replace('/', '.')}" for c in self.counters()
        )

    def signal_values(self) -> tuple[float, ...]:
        return tuple(float(self.tally.get(c, 0)) for c in self.counters())


__all__ = ["TO_BOARDS_KINDS", "TO_PC_KINDS", "WireFuzzer"]
