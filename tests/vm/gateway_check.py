"""Run inside the SocketCAN VM (``test_socketcan_vm.py``): the external PC's gateway carries
the bus ``rig`` to the kernel's ``vcan0`` (``pc.socketcan``) and a python-can ``socketcan``
program on ``vcan0`` talks to the emulated board side through it, both ways; an interface the
kernel does not have is refused with the reason. Prints one line per check."""

from __future__ import annotations

import time
import uuid

import can

from bus.can.endpoint import CanEndpoint
from bus.can.transports import open_can_bus
from bus.config import CanBusConfig, LinkConfig
from bus.errors import ConfigError
from bus.messages import CanFrame
from hil.runtime.gateway import GatewayNode, open_outside

P = 1_000_000


def main() -> None:
    cfg = CanBusConfig(name="rig", interface="memory", pc_link=LinkConfig(latency_ns=0))
    ns = uuid.uuid4().hex
    inside_b = open_can_bus(cfg, "boards", namespace=ns)
    inside_p = open_can_bus(cfg, "pc", namespace=ns)
    outside = open_outside(None, "rig", {"rig": cfg}, {"rig": "vcan0"})
    program = can.Bus(interface="socketcan", channel="vcan0", fd=True)
    boards = CanEndpoint(inside_b, cfg, "boards", 1, P)
    gateway = GatewayNode(P, {"rig": CanEndpoint(inside_p, cfg, "pc", 1, P)}, outside)
    try:
        program.send(
            can.Message(arbitration_id=0x301, data=bytes(range(8)), is_fd=True,
                        bitrate_switch=True, is_extended_id=False)
        )  # fmt: skip
        time.sleep(0.2)  # the kernel delivers to the gateway's socket
        gateway.tick(0)
        boards.receive(0)
        got = boards.receive(P)
        print("BOARDS_GOT", [(hex(f.arbitration_id), f.t_ns, f.data.hex()) for f in got])
        boards.send([CanFrame(0x181, bytes(range(20)), P)], P)
        gateway.tick(1)
        names, values = gateway.tick(2)
        m = program.recv(5.0)
        print("PROGRAM_GOT", None if m is None else (hex(m.arbitration_id), m.is_fd, m.data.hex()))
        c = dict(zip(names, values, strict=True))
        print("COUNTS", *(int(c[f"gateway/rig/{k}"]) for k in
                          ("frames_in", "frames_out", "rejected", "send_failed")))  # fmt: skip
    finally:
        for bus in (inside_b, inside_p, program, *outside.values()):
            bus.shutdown()
    try:
        open_outside(None, "rig", {"rig": cfg}, {"rig": "vcan9"})
        print("REFUSED no")
    except ConfigError as e:
        print("REFUSED", "vcan9" in str(e) and "unusable" in str(e))


if __name__ == "__main__":
    main()
