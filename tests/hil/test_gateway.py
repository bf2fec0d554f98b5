"""The external PC's gateway, tick by tick on memory buses (a python-can program on the
outside bus): outside frames are stamped with the tick they arrive in and pass the PC link
and the wire model as the project's PC's would; frames the bus cannot carry are counted."""

from __future__ import annotations

import uuid

import can

from bus.can.endpoint import CanEndpoint
from bus.can.transports import open_can_bus
from bus.config import CanBusConfig, LinkConfig
from bus.messages import CanFrame
from hil.runtime.gateway import GatewayNode

P = 1_000_000


def _rig(fd: bool = True, latency_ns: int = 0):  # type: ignore[no-untyped-def]
    cfg = CanBusConfig(
        name="rig", interface="memory", fd=fd, pc_link=LinkConfig(latency_ns=latency_ns)
    )
    ns = uuid.uuid4().hex
    inside_b = open_can_bus(cfg, "boards", namespace=ns)
    inside_p = open_can_bus(cfg, "pc", namespace=ns)
    outside = open_can_bus(cfg.model_copy(update={"channel": "outside"}), "gw", namespace=ns)
    program = can.Bus(interface="hil_memory", channel=f"{ns}/outside", ignore_config=True)
    boards = CanEndpoint(inside_b, cfg, "boards", 1, P)
    gateway = GatewayNode(P, {"rig": CanEndpoint(inside_p, cfg, "pc", 1, P)}, {"rig": outside})
    return boards, gateway, program, [inside_b, inside_p, outside, program]


def _msg(aid: int, n: int, **kw: object) -> can.Message:
    """An 11-bit data frame (python-can's default is an extended id) stamped 123.456 s."""
    args: dict[str, object] = {"is_extended_id": False, **kw}
    return can.Message(arbitration_id=aid, data=bytes(n), timestamp=123.456, **args)  # type: ignore[arg-type]


def test_outside_frames_are_stamped_with_their_tick_and_reach_the_boards() -> None:
    boards, gateway, program, opened = _rig()
    try:
        for k in range(5):
            boards.receive(k * P), gateway.tick(k), boards.send((), k * P)
        program.send(_msg(0x301, 8, is_fd=True, bitrate_switch=True))  # CMD_POSITION_1
        program.send(_msg(0x301, 8, is_extended_id=True))  # not an 11-bit frame
        program.send(
            can.Message(arbitration_id=0x301, is_extended_id=False, is_remote_frame=True, dlc=8)
        )
        names, values = gateway.tick(5)  # drained at tick 5: sent at 5 ms
        counts = dict(zip(names, values, strict=True))
        assert counts["gateway/rig/frames_in"] == 1 and counts["gateway/rig/rejected"] == 2
        assert boards.receive(5 * P) == ()  # usable one receiver period after its send
        (got,) = boards.receive(6 * P)
        assert (got.arbitration_id, got.t_ns, len(got.data)) == (0x301, 5 * P, 8)
    finally:
        for b in opened:
            b.shutdown()


def test_board_frames_go_out_through_the_pc_link_stamped_in_simulated_time() -> None:
    """15 ms each way: a STATUS sent at 10 ms is out at the first gateway tick ≥ 25 ms."""
    boards, gateway, program, opened = _rig(latency_ns=15_000_000)
    try:
        out: list[tuple[int, can.Message]] = []
        for k in range(40):
            boards.receive(k * P)
            frames = (_msg(0x181, 20),) if k == 10 else ()
            boards.send(frames, k * P)  # type: ignore[arg-type]
            gateway.tick(k)
            while (m := program.recv(timeout=0)) is not None:
                out.append((k, m))
        ((k, m),) = out
        assert k == 26  # wire end ≈ 10.05 ms + 15 ms → the first tick ≥ it
        assert m.arbitration_id == 0x181 and m.timestamp == 26 * P / 1e9
    finally:
        for b in opened:
            b.shutdown()


def test_an_fd_frame_on_a_classic_bus_is_rejected() -> None:
    _, gateway, program, opened = _rig(fd=False)
    try:
        program.send(_msg(0x301, 12, is_fd=True))
        program.send(_msg(0x301, 8))
        _, values = gateway.tick(0)
        assert values[:3] == (1, 0, 1)  # frames_in, frames_out, rejected
    finally:
        for b in opened:
            b.shutdown()


def test_a_bus_on_a_kernel_can_interface_goes_through_python_can() -> None:
    """The SocketCAN path of the gateway (``pc.socketcan``) on python-can's ``virtual``
    interface, the same python-can API the kernel's sockets are reached through: a program's
    command reaches the boards, a board's frame reaches the program, a frame the interface
    cannot send is counted."""
    from hil.runtime.outside_can import PythonCanOutside

    cfg = CanBusConfig(name="rig", interface="memory", pc_link=LinkConfig(latency_ns=0))
    ns, channel = uuid.uuid4().hex, uuid.uuid4().hex
    inside_b = open_can_bus(cfg, "boards", namespace=ns)
    inside_p = open_can_bus(cfg, "pc", namespace=ns)
    kernel = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    program = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    outside = PythonCanOutside(kernel)
    boards = CanEndpoint(inside_b, cfg, "boards", 1, P)
    gateway = GatewayNode(P, {"rig": CanEndpoint(inside_p, cfg, "pc", 1, P)}, {"rig": outside})
    try:
        program.send(_msg(0x301, 8, is_fd=True, bitrate_switch=True))
        gateway.tick(0), boards.receive(0)
        (got,) = boards.receive(P)
        assert (got.arbitration_id, got.t_ns) == (0x301, 0)
        boards.send([CanFrame(0x181, bytes(20), P)], P)  # a STATUS at 1 ms
        gateway.tick(1)
        names, values = gateway.tick(2)
        msg = program.recv(1.0)
        assert msg is not None and (msg.arbitration_id, len(msg.data), msg.is_fd) == (
            0x181,
            20,
            True,
        )
        counts = dict(zip(names, values, strict=True))
        assert counts["gateway/rig/frames_out"] == 1 and counts["gateway/rig/frames_in"] == 1
        assert counts["gateway/rig/send_failed"] == 0
        kernel.shutdown()  # the interface gone: sends fail, counted, the tick goes on
        outside.send_frames([(0.0, 0x181, bytes(20), True)])
        assert outside.send_failed == 1
    finally:
        for b in (inside_b, inside_p, program):
            b.shutdown()


def test_a_socketcan_bus_the_kernel_lacks_is_refused_naming_the_field(tmp_path) -> None:
    import pytest

    from bus.can.transports import socketcan_status
    from bus.errors import ConfigError
    from hil.config import CONFIG_DIR, load_scenario
    from hil.runtime import run_scenario

    if socketcan_status("vcan0")[0]:
        pytest.skip("this kernel has vcan0: the run would start (tests/vm runs it)")
    s = load_scenario(CONFIG_DIR / "single_joint_socketcan.yaml", duration_s=0.1)
    with pytest.raises(
        ConfigError, match=r"pc\.socketcan: bus 'rig' on SocketCAN interface 'vcan0'"
    ):
        run_scenario(s, out_dir=tmp_path)
    bad = load_scenario(
        CONFIG_DIR / "single_joint_external.yaml",
        duration_s=0.1,
        pc={"controller": "external", "socketcan": {"nope": "vcan0"}},
    )
    with pytest.raises(ConfigError, match=r"pc\.socketcan: no bus \['nope'\]"):
        run_scenario(bad, out_dir=tmp_path)
