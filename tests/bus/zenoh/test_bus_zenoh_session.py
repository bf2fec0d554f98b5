"""Zenoh session config (no multicast, loopback by default), key space, batch format."""

from __future__ import annotations

import json

import can
import pytest

from bus import keys
from bus.can.wire import decode_batch, encode_batch, encode_frame
from bus.config import ZenohConfig
from bus.errors import ConfigError, ProtocolError, TransportError
from bus.zenoh.session import (
    build_config,
    close_session,
    free_tcp_port,
    loopback_endpoint,
    open_session,
    wait_for_peers,
)


def _get(cfg, key: str):
    value = cfg.get_json(key)
    return json.loads(value) if isinstance(value, str) else value


def test_multicast_scouting_is_always_off() -> None:
    for zc in (ZenohConfig(), ZenohConfig(listen=("tcp/127.0.0.1:7447",))):
        z = build_config(zc)
        assert _get(z, "scouting/multicast/enabled") is False
        assert _get(z, "timestamping/enabled") is False


def test_default_listens_on_loopback_only_and_gossips_only_with_endpoints() -> None:
    z = build_config(ZenohConfig())
    assert _get(z, "listen/endpoints") == ["tcp/127.0.0.1:0"]
    assert _get(z, "connect/endpoints") == []
    assert _get(z, "scouting/gossip/enabled") is False
    z = build_config(ZenohConfig(connect=("tcp/127.0.0.1:7447",)))
    assert _get(z, "scouting/gossip/enabled") is True
    assert _get(z, "connect/endpoints") == ["tcp/127.0.0.1:7447"]


def test_client_needs_an_endpoint_and_endpoints_need_a_protocol() -> None:
    with pytest.raises(ConfigError, match="client"):
        build_config(ZenohConfig(mode="client"))
    with pytest.raises(ConfigError, match="tcp/<host>:<port>"):
        build_config(ZenohConfig(listen=("127.0.0.1:7447",)))


def test_sessions_meet_over_explicit_loopback_endpoints() -> None:
    ep = loopback_endpoint()
    a = open_session(ZenohConfig(listen=(ep,)))
    try:
        with pytest.raises(TransportError, match="cannot open"):
            open_session(ZenohConfig(listen=(ep,)))  # the port is taken
        b = open_session(ZenohConfig(connect=(ep,)))
        wait_for_peers(b, 1, 5.0)
        wait_for_peers(a, 1, 5.0)
        close_session(b)
        close_session(b)  # idempotent
    finally:
        close_session(a)


def test_free_port() -> None:
    assert 1024 <= free_tcp_port() < 65536
    assert loopback_endpoint(7447) == "tcp/127.0.0.1:7447"


def test_key_space() -> None:
    assert keys.can("rig", "left_leg") == "hil/rig/can/left_leg"
    assert keys.plant_sensors("coman") == "hil/coman/plant/sensors"
    assert keys.plant_voltages("coman") == "hil/coman/plant/voltages"
    assert keys.ack("rig", "pc") == "hil/rig/ack/pc"
    assert keys.ack("rig", "*") == "hil/rig/ack/*"
    assert keys.truth("rig", "joints") == "hil/rig/truth/joints"
    assert keys.truth_all("rig") == "hil/rig/truth/**"
    assert keys.clock("rig") == "hil/rig/clock"
    assert keys.push("rig") == "hil/rig/push"
    assert keys.ft("rig", "l_ankle") == "hil/rig/ft/l_ankle"
    assert keys.can_node("rig", "b", "pc") == "hil/rig/can/b/nodes/pc"
    assert keys.can_side("rig", "b", "boards") == "hil/rig/can/b/boards"
    assert keys.can_side("rig", "b", "*") == "hil/rig/can/b/*"
    assert keys.can_all("rig") == "hil/rig/can/*/*"
    for bad in ("a/b", "", "x*", "$x", "a b"):
        with pytest.raises(ConfigError):
            keys.can("rig", bad)
    with pytest.raises(ConfigError, match="side 'nodes'"):
        keys.can_side("rig", "b", "nodes")


def test_batch_format_round_trip_and_malformed() -> None:
    msgs = [
        can.Message(arbitration_id=0x1ABCDEF, is_extended_id=True, data=b"\x01", timestamp=1.5),
        can.Message(arbitration_id=0x10, is_extended_id=False, is_remote_frame=True, dlc=4),
        can.Message(is_error_frame=True, timestamp=2.0),
        can.Message(arbitration_id=0x181, is_extended_id=False, is_fd=True, bitrate_switch=True,
                    error_state_indicator=True, data=bytes(64), timestamp=3.0),
    ]  # fmt: skip
    payload = encode_batch("node-1", 7, [encode_frame(m, round(m.timestamp * 1e9)) for m in msgs])
    sender, seq, got = decode_batch(payload)
    assert (sender, seq) == ("node-1", 7)
    for m, g in zip(msgs, got, strict=True):
        assert m.equals(g, timestamp_delta=0, check_channel=False, check_direction=False)
    with pytest.raises(ProtocolError):
        decode_batch(payload[:-3])
    with pytest.raises(ProtocolError):
        decode_batch(b"XX" + payload[2:])


def test_a_node_shuts_down_every_open_zenoh_can_bus_before_its_session() -> None:
    from bus.can.transports import open_can_bus
    from bus.config import CanBusConfig
    from bus.zenoh.can_bus import shutdown_open_buses
    from bus.zenoh.session import loopback_endpoint

    cfg = CanBusConfig(name="shut", interface="hil_zenoh", channel="shut")
    ep = loopback_endpoint()
    a = open_can_bus(cfg, "a", ZenohConfig(listen=(ep,)), "shut")
    b = open_can_bus(cfg, "b", ZenohConfig(connect=(ep,)), "shut", polled=True)
    b.shutdown()  # already shut down: not counted again
    assert shutdown_open_buses() == 1
    assert a._is_shutdown and b._is_shutdown
    assert shutdown_open_buses() == 0


def test_a_client_reconnects_to_a_restarted_router_and_traffic_resumes() -> None:
    """The router closed and opened again on the same endpoint: both clients find it again
    (retried every 250 ms..1 s, ``connect/retry``), their subscriber is redeclared, samples
    flow again; what was put while it was down is gone (nothing queues it)."""
    import threading
    import time

    ep = loopback_endpoint()
    retry = _get(build_config(ZenohConfig(mode="client", connect=(ep,))), "connect/retry")
    assert retry == {"period_init_ms": 250, "period_max_ms": 1000, "period_increase_factor": 2}
    router = open_session(ZenohConfig(mode="router", listen=(ep,)))
    a = open_session(ZenohConfig(mode="client", connect=(ep,)), connect_timeout_s=10)
    b = open_session(ZenohConfig(mode="client", connect=(ep,)), connect_timeout_s=10)
    got: list[bytes] = []
    lock = threading.Lock()

    def on(sample) -> None:  # type: ignore[no-untyped-def]
        with lock:
            got.append(sample.payload.to_bytes())

    sub = b.declare_subscriber("hil/test/reconnect", on)
    pub = a.declare_publisher("hil/test/reconnect")
    try:

        def until(cond, timeout_s: float) -> bool:  # type: ignore[no-untyped-def]
            deadline = time.monotonic() + timeout_s
            while time.monotonic() < deadline:
                pub.put(b"x")
                time.sleep(0.02)
                with lock:
                    if cond():
                        return True
            return False

        assert until(lambda: len(got) > 3, 10.0)
        close_session(router)
        time.sleep(1.0)
        assert a.info.routers_zid() == [] and b.info.routers_zid() == []
        with lock:
            got.clear()
        router = open_session(ZenohConfig(mode="router", listen=(ep,)))
        assert until(lambda: len(got) > 3, 10.0), "no traffic after the router came back"
        assert len(a.info.routers_zid()) == len(b.info.routers_zid()) == 1
    finally:
        sub.undeclare()
        for s in (a, b, router):
            close_session(s)
