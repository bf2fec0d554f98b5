"""An external PC for the single-joint rig, as a third party would write it: python-can,
cantools and the project's DBC file only (no package of the project is imported).

It joins the emulator's CAN bus through python-can's ``hil_zenoh`` interface, enables board
1, sends CMD_POSITION_1 with a 1 Hz sine at 1 kHz on the wall clock for ``--seconds``,
reads STATUS_1 back, then sends CMD_DAMPING_1 and ENABLE_1(0) and leaves. A board that
latched a fault (e.g. COMM_TIMEOUT when this program was not scheduled for 20 ms) is
re-enabled with ClearFaults, and counted. It writes a JSON summary: STATUS frames read, the
position RMS error after the fade-in against the reference of the command the board had
last accepted (STATUS.CmdSeq: how well the rig follows its commands, whatever this
program's own scheduling) and against the reference at each STATUS's arrival (what this
program sees end to end), the states seen, the fault bits, the re-enables, and the round
trip of a command (sent → its Seq echoed in STATUS.CmdSeq), ms.

    python external_rig_controller.py --connect tcp/127.0.0.1:PORT --dbc humanoid_hil.dbc \
        --out result.json
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time

import can
import cantools

ENABLED_POSITION = 0x23  # StateMode: state ENABLED (2) << 4 | mode POSITION (3)
FAULT = 3  # StateMode >> 4
REENABLE_S = 0.05  # a latched fault is cleared (ENABLE_1 with ClearFaults) at most this often


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--connect", required=True, help="the emulator's Zenoh endpoint")
    ap.add_argument("--channel", default="rig")
    ap.add_argument("--robot", default="rig")
    ap.add_argument("--dbc", required=True)
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--amplitude", type=float, default=0.3, help="rad")
    ap.add_argument("--frequency", type=float, default=1.0, help="Hz")
    ap.add_argument("--rate", type=float, default=1000.0, help="command rate, Hz")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()

    db = cantools.database.load_file(a.dbc)
    enable = db.get_message_by_name("ENABLE_1")
    position = db.get_message_by_name("CMD_POSITION_1")
    damping = db.get_message_by_name("CMD_DAMPING_1")
    status = db.get_message_by_name("STATUS_1")

    bus = can.Bus(
        interface="hil_zenoh",
        channel=a.channel,
        robot=a.robot,
        node="external_pc",
        connect=a.connect,
        fd=True,
        batch=False,  # every send() goes out at once
        receive_own_messages=False,
        ignore_config=True,
    )

    def send(msg: cantools.database.Message, **signals: float) -> None:
        data = msg.encode(signals)
        bus.send(can.Message(arbitration_id=msg.frame_id, data=data, is_extended_id=False,
                             is_fd=True, bitrate_switch=True))  # fmt: skip

    rows: list[tuple[float, float, float, float]] = []  # arrival s, position, refs
    ref_of: dict[int, float] = {}  # the reference sent with each command Seq
    states: set[int] = set()
    faults = 0
    sent_at: dict[int, float] = {}
    rtts: list[float] = []
    last_echo = -1
    reenables = 0
    last_reenable = -1.0

    def reference(t: float) -> float:
        fade = min(max(t / 0.5, 0.0), 1.0)
        return fade * a.amplitude * math.sin(2 * math.pi * a.frequency * t)

    def drain(t0: float, recover: bool = True) -> None:
        nonlocal faults, last_echo, reenables, last_reenable
        while (m := bus.recv(timeout=0)) is not None:
            if m.arbitration_id != status.frame_id:
                continue
            now = time.monotonic()
            d = status.decode(m.data, decode_choices=False)
            states.add(int(d["StateMode"]))
            faults |= int(d["Faults"])
            if recover and int(d["StateMode"]) >> 4 == FAULT and now - last_reenable > REENABLE_S:
                send(enable, Enable=1, ClearFaults=1)
                reenables += 1
                last_reenable = now
            echo = int(d["CmdSeq"])
            accepted = ref_of.get(echo, math.nan)
            rows.append((now - t0, float(d["MotorPosition"]), accepted, reference(now - t0)))
            if echo != last_echo and echo in sent_at:
                rtts.append((now - sent_at.pop(echo)) * 1e3)
                last_echo = echo

    # the emulator starts once this bus has joined; its first STATUS says it runs
    deadline = time.monotonic() + 60.0
    while bus.recv(timeout=0.1) is None:
        if time.monotonic() > deadline:
            raise SystemExit("no STATUS from the emulator within 60 s")
    period = 1.0 / a.rate
    for _ in range(5):
        send(enable, Enable=1, ClearFaults=1)
        time.sleep(0.002)
    t0 = time.monotonic()
    k = 0
    while (t := time.monotonic() - t0) < a.seconds:
        seq = k % 256
        sent_at[seq] = time.monotonic()
        ref_of[seq] = reference(t)
        send(position, Seq=seq, Flags=0, PositionRef=ref_of[seq], Reserved=0)
        drain(t0)
        k += 1
        pause = t0 + k * period - time.monotonic()
        if pause > 0:
            time.sleep(pause)
    send(damping, Seq=k % 256, Flags=0)
    send(enable, Enable=0, ClearFaults=0)
    time.sleep(0.05)
    drain(t0, recover=False)
    bus.shutdown()

    def rms(errors: list[float]) -> float:
        errors = [e for e in errors if not math.isnan(e)]
        return math.sqrt(sum(e * e for e in errors) / len(errors)) if errors else math.nan

    late = [r for r in rows if r[0] >= 1.0]
    positions = [p for _, p, _, _ in rows]
    summary = {
        "commands_sent": k,
        "status_frames": len(rows),
        "rms_error_rad": rms([p - r for _, p, r, _ in late]),
        "rms_error_vs_wall_rad": rms([p - r for _, p, _, r in late]),
        "position_range_rad": [min(positions), max(positions)] if rows else None,
        "enabled_position_seen": ENABLED_POSITION in states,
        "states": sorted(states),
        "faults": faults,
        "reenables": reenables,
        "round_trip_ms_median": statistics.median(rtts) if rtts else None,
        "round_trips": len(rtts),
    }
    with open(a.out, "w") as f:
        json.dump(summary, f, indent=2)
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
