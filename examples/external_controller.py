"""A third-party PC controller for the emulated robot: python-can, cantools and the project's
DBC file only (no package of humanoid-hil is imported).

It joins each of the emulator's CAN buses through python-can's ``hil_zenoh`` interface (the
emulator started with ``pc: {controller: external}`` writes where: ``OUT/external.json``), or
with ``--interface socketcan`` a kernel CAN interface the emulator carries a bus to
(``pc.socketcan``, e.g. ``configs/single_joint_socketcan.yaml`` on ``vcan0``),
finds the boards of each bus from their STATUS frames, enables them and closes the loop at
``--rate`` Hz on the wall clock in POSITION mode (the boards' joint-space PD):

* ``--mode sine``: every joint follows ``amplitude · sin(2π f t)`` around zero (faded in
  over 0.5 s); the single-joint rig's demo;
* ``--mode hold``: every joint holds the angle it had when enabled; the whole robot stands.

``--cut-at S --cut-for D`` tries the link-cut fault: at S every bus is shut down (its Zenoh
session closed) and reopened D later; the boards' watchdogs trip meanwhile, and the latched
faults are cleared by re-enabling, as always (summary ``cut``: when, the fault bits seen after
reopening, the seconds until a board was back in ENABLED/POSITION).

It stops after ``--seconds`` (0: until Ctrl-C): every board is sent CMD_DAMPING, then
ENABLE 0, and the program leaves. A board that latched a fault (e.g. COMM_TIMEOUT when this
program was not scheduled for its watchdog time) is re-enabled with ClearFaults, and
counted. With ``--out`` it writes a JSON summary: commands sent, STATUS frames read, the
motor-side position RMS error after the first second against the reference of the command each board
had last accepted (STATUS.CmdSeq) and against the reference at each STATUS's arrival, the
states seen, the fault bits, the re-enables, and the command round trip (sent → its Seq
echoed in STATUS.CmdSeq), ms.

    python examples/external_controller.py --external out/ext/external.json \
        --dbc bus/can/protocol/humanoid_hil.dbc --mode sine --seconds 10
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import statistics
import time
from dataclasses import dataclass, field

import can
import cantools

ENABLED, FAULT = 2, 3  # StateMode >> 4
ENABLED_POSITION = 0x23  # StateMode: state ENABLED (2) << 4 | mode POSITION (3)
REENABLE_S = 0.05  # a latched fault is cleared at most this often per board
FADE_S = 0.5
INVALID_RAD = 1000.0  # a STATUS position beyond this is the DBC's "no value" code


@dataclass
class Board:
    """One motor board as this program knows it: its bus, node id, and what it reported."""

    bus: can.BusABC
    node: int
    start_rad: float
    ref_of: dict[int, float] = field(default_factory=dict)  # reference sent with each Seq
    sent_at: dict[int, float] = field(default_factory=dict)
    last_echo: int = -1
    last_reenable: float = -1.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--external", help="the emulator's external.json (connect, robot, channels)")
    ap.add_argument("--connect", help="the emulator's Zenoh endpoint (instead of --external)")
    ap.add_argument("--interface", choices=("hil_zenoh", "socketcan"), default="hil_zenoh")
    ap.add_argument("--channel", action="append", default=[],
                    help="a bus (repeatable); socketcan: its interface")  # fmt: skip
    ap.add_argument("--robot", default="rig")
    ap.add_argument("--dbc", required=True, help="bus/can/protocol/humanoid_hil.dbc")
    ap.add_argument("--mode", choices=("sine", "hold"), default="sine")
    ap.add_argument("--seconds", type=float, default=4.0, help="0: until Ctrl-C")
    ap.add_argument("--amplitude", type=float, default=0.3, help="sine amplitude, rad")
    ap.add_argument("--frequency", type=float, default=1.0, help="sine frequency, Hz")
    ap.add_argument("--rate", type=float, default=1000.0, help="command rate, Hz")
    ap.add_argument("--out", help="write the JSON summary here")
    ap.add_argument("--cut-at", type=float, help="cut this program's link at this time, s: "
                    "close every bus (its Zenoh session) ...")  # fmt: skip
    ap.add_argument("--cut-for", type=float, default=0.5, help="... and reopen it after this, s")
    a = ap.parse_args()
    connect, robot, channels = a.connect, a.robot, list(a.channel)
    if a.external:
        with open(a.external) as f:
            ext = json.load(f)
        connect, robot = connect or ext["connect"][0], ext["robot"]
        channels = channels or list(ext["channels"])
    if a.interface == "socketcan" and not channels:
        ap.error("--interface socketcan needs --channel (the interface, e.g. vcan0)")
    if a.interface == "hil_zenoh" and (not connect or not channels):
        ap.error("give --external, or --connect and --channel")

    db = cantools.database.load_file(a.dbc)
    msg = {m.name: m for m in db.messages}
    status_node = {m.frame_id: int(m.name.split("_")[1]) for m in db.messages
                   if m.name.startswith("STATUS_") and m.name[7:].isdigit()}  # fmt: skip

    def open_buses() -> list[can.BusABC]:
        if a.interface == "socketcan":  # the emulator's pc.socketcan: channel = the interface
            return [can.Bus(interface="socketcan", channel=ch, fd=True) for ch in channels]
        return [
            can.Bus(interface="hil_zenoh", channel=ch, robot=robot, connect=connect, fd=True,
                    batch=False, node=f"external_pc_{ch}", ignore_config=True)
            for ch in channels
        ]  # fmt: skip

    buses = open_buses()

    def send(bus: can.BusABC, name: str, **signals: float) -> None:
        m = msg[name]
        bus.send(can.Message(arbitration_id=m.frame_id, data=m.encode(signals),
                             is_extended_id=False, is_fd=True, bitrate_switch=True))  # fmt: skip

    # discover the boards: the emulator starts once every bus has joined; listen 0.2 s more
    boards: dict[tuple[int, int], Board] = {}
    deadline, quiet_until = time.monotonic() + 60.0, math.inf
    while time.monotonic() < min(deadline, quiet_until):
        for i, bus in enumerate(buses):
            while (m := bus.recv(timeout=0.001)) is not None:
                node = status_node.get(m.arbitration_id)
                if node is None:
                    continue
                d = msg[f"STATUS_{node}"].decode(m.data, decode_choices=False)
                position = float(d["MotorPosition"])
                valid = abs(position) < INVALID_RAD  # a board without sensors sends the code
                if (i, node) not in boards:
                    boards[(i, node)] = Board(bus, node, position if valid else 0.0)
                    quiet_until = min(quiet_until, time.monotonic() + 0.2)
                elif valid:
                    boards[(i, node)].start_rad = position
    if not boards:
        raise SystemExit("no STATUS from the emulator within 60 s")

    stop = False

    def on_sigint(*_: object) -> None:
        nonlocal stop
        stop = True

    signal.signal(signal.SIGINT, on_sigint)
    rows: list[tuple[float, float, float]] = []  # arrival s, error vs accepted, vs wall
    positions: list[float] = []
    rtts: list[float] = []
    states: set[int] = set()
    faults = reenables = 0
    cut: dict[str, float | int | None] = {}  # the link cut's figures (--cut-at)

    def reference(b: Board, t: float) -> float:
        if a.mode == "hold":
            return b.start_rad
        fade = min(max(t / FADE_S, 0.0), 1.0)
        return fade * a.amplitude * math.sin(2 * math.pi * a.frequency * t)

    def drain(t0: float, recover: bool = True) -> None:
        nonlocal faults, reenables
        reopened = cut.get("reopened_s")
        for i, bus in enumerate(buses):
            while (m := bus.recv(timeout=0)) is not None:
                b = boards.get((i, status_node.get(m.arbitration_id, -1)))
                if b is None:
                    continue
                now = time.monotonic()
                d = msg[f"STATUS_{b.node}"].decode(m.data, decode_choices=False)
                state_mode = int(d["StateMode"])
                states.add(state_mode)
                faults |= int(d["Faults"])
                if isinstance(reopened, float):  # after a cut: what the boards latched
                    cut["faults_after"] = int(cut.get("faults_after") or 0) | int(d["Faults"])
                    if state_mode == ENABLED_POSITION and cut.get("recovered_s") is None:
                        cut["recovered_s"] = now - t0 - reopened
                if recover and state_mode >> 4 == FAULT and now - b.last_reenable > REENABLE_S:
                    send(bus, f"ENABLE_{b.node}", Enable=1, ClearFaults=1)
                    reenables += 1
                    b.last_reenable = now
                echo = int(d["CmdSeq"])
                position = float(d["MotorPosition"])  # POSITION mode: the motor side
                accepted = b.ref_of.get(echo, math.nan)
                positions.append(position)
                rows.append((now - t0, position - accepted, position - reference(b, now - t0)))
                if echo != b.last_echo and echo in b.sent_at:
                    rtts.append((now - b.sent_at.pop(echo)) * 1e3)
                    b.last_echo = echo

    for _ in range(5):
        for b in boards.values():
            send(b.bus, f"ENABLE_{b.node}", Enable=1, ClearFaults=1)
        time.sleep(0.002)
    period = 1.0 / a.rate
    t0 = time.monotonic()
    k = 0
    while not stop and (a.seconds <= 0 or time.monotonic() - t0 < a.seconds):
        t, seq = time.monotonic() - t0, k % 256
        if a.cut_at is not None and t >= a.cut_at and not cut:
            for bus in buses:  # the link is cut: every session closed ...
                bus.shutdown()
            cut["closed_s"] = t
            time.sleep(a.cut_for)
            buses[:] = open_buses()  # ... and reopened; a board in FAULT is re-enabled
            for (i, _), b in boards.items():
                b.bus = buses[i]
            cut["reopened_s"] = time.monotonic() - t0
            cut["recovered_s"] = None
            continue
        for b in boards.values():
            b.sent_at[seq], b.ref_of[seq] = time.monotonic(), reference(b, t)
            send(b.bus, f"CMD_POSITION_{b.node}", Seq=seq, Flags=0, PositionRef=b.ref_of[seq],
                 Reserved=0)  # fmt: skip
        drain(t0)
        k += 1
        pause = t0 + k * period - time.monotonic()
        if pause > 0:
            time.sleep(pause)
    for b in boards.values():  # stop cleanly: damping, then disabled
        send(b.bus, f"CMD_DAMPING_{b.node}", Seq=k % 256, Flags=0)
        send(b.bus, f"ENABLE_{b.node}", Enable=0, ClearFaults=0)
    time.sleep(0.05)
    drain(t0, recover=False)
    for bus in buses:
        bus.shutdown()

    def rms(errors: list[float]) -> float:
        errors = [e for e in errors if not math.isnan(e)]
        return math.sqrt(sum(e * e for e in errors) / len(errors)) if errors else math.nan

    late = [r for r in rows if r[0] >= 1.0]
    summary = {
        "boards": sorted(f"{channels[i]}:{n}" for i, n in boards),
        "commands_sent": k,
        "status_frames": len(rows),
        "rms_error_rad": rms([e for _, e, _ in late]),
        "rms_error_vs_wall_rad": rms([e for _, _, e in late]),
        "position_range_rad": [min(positions), max(positions)] if positions else None,
        "enabled_seen": any(s >> 4 == ENABLED for s in states),
        "enabled_position_seen": ENABLED_POSITION in states,
        "states": sorted(states),
        "faults": faults,
        "reenables": reenables,
        "round_trip_ms_median": statistics.median(rtts) if rtts else None,
        "round_trips": len(rtts),
        "cut": cut or None,
    }
    if a.out:
        with open(a.out, "w") as f:
            json.dump(summary, f, indent=2)
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
