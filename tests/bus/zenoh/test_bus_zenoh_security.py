"""Zenoh access control and TLS with real sessions on 127.0.0.1 (multicast scouting off):
the router refuses a foreign session's board commands and sensor data (they reach no
subscriber) while the PC's and the plant's arrive; sessions without a login, or without the
right certificate, cannot join."""

from __future__ import annotations

import json
import threading
from collections.abc import Iterator
from pathlib import Path

import can
import pytest
import zenoh

from bus import keys
from bus.config import AccessControlConfig, TlsConfig, ZenohConfig
from bus.errors import ConfigError, TransportError
from bus.zenoh.can_bus import ZenohCanBus
from bus.zenoh.security import acl_json
from bus.zenoh.session import (
    build_config,
    close_session,
    loopback_endpoint,
    open_session,
    wait_until_matched,
)
from hil.certs import make_certs

ROBOT = "rig"
N = 20
JOIN_S = 1.0  # a refused client fails at once or after this


@pytest.fixture
def users_file(tmp_path: Path) -> Path:
    p = tmp_path / "zenoh_users.txt"
    p.write_text("plant:pl4nt\nboards:b0ards\npc:p-c\nsupervisor:sup\nguest:guest\n")
    return p


def _ac(users_file: Path) -> AccessControlConfig:
    return AccessControlConfig(enabled=True, users_file=str(users_file))


@pytest.fixture
def router(users_file: Path) -> Iterator[tuple[str, AccessControlConfig]]:
    ep = loopback_endpoint()
    ac = _ac(users_file)
    r = open_session(ZenohConfig(mode="router", listen=(ep,), robot=ROBOT, access_control=ac))
    yield ep, ac
    close_session(r)


def _client(ep: str, ac: AccessControlConfig, role: str | None) -> zenoh.Session:
    cfg = ZenohConfig(mode="client", connect=(ep,), robot=ROBOT, access_control=ac, role=role)
    return open_session(cfg, connect_timeout_s=JOIN_S)


def _foreign(ep: str) -> zenoh.Session:
    """A session of someone else: a valid login (``guest``) that is none of the roles."""
    z = build_config(ZenohConfig(mode="client", connect=(ep,)), connect_timeout_s=JOIN_S)
    z.insert_json5("transport/auth/usrpwd/user", json.dumps("guest"))
    z.insert_json5("transport/auth/usrpwd/password", json.dumps("guest"))
    return zenoh.open(z)


class Inbox:
    """Samples of one subscriber, by payload; ``marker`` arrives after the rest of a run."""

    def __init__(self) -> None:
        self.got: list[bytes] = []
        self.cv = threading.Condition()

    def on(self, sample: zenoh.Sample) -> None:
        with self.cv:
            self.got.append(sample.payload.to_bytes())
            self.cv.notify_all()

    def wait_for(self, payload: bytes, timeout_s: float = 10.0) -> None:
        with self.cv:
            assert self.cv.wait_for(lambda: payload in self.got, timeout_s), self.got


def test_only_the_pc_commands_the_boards_and_only_the_plant_publishes_sensors(
    router: tuple[str, AccessControlConfig],
) -> None:
    ep, ac = router
    boards, pc, plant = (_client(ep, ac, r) for r in ("boards", "pc", "plant"))
    foreign = _foreign(ep)
    opts = {"robot": ROBOT, "fd": False}
    board_bus = ZenohCanBus("rig", session=boards, node="boards", **opts)
    pc_bus = ZenohCanBus("rig", session=pc, node="pc", **opts)
    intruder = ZenohCanBus("rig", session=foreign, node="intruder", **opts)
    sensors = Inbox()
    sub = boards.declare_subscriber(keys.plant_sensors(ROBOT), sensors.on)
    markers = Inbox()  # an open key: the foreign session's last word, in order after the rest
    sub_marker = boards.declare_subscriber(keys.push(ROBOT), markers.on)
    try:
        for bus in (pc_bus, intruder):
            bus.wait_for_nodes(["boards"], 10.0)  # the intruder sees the boards, too
        pub_plant = plant.declare_publisher(keys.plant_sensors(ROBOT))
        pub_foreign = foreign.declare_publisher(keys.plant_sensors(ROBOT))
        pub_marker = foreign.declare_publisher(keys.push(ROBOT))
        for p in (pub_plant, pub_foreign, pub_marker):
            wait_until_matched(p, 10.0)  # the boards' subscribers are known to every sender
        for i in range(N):  # COMMAND frames (function code 0x2, node 1) from both
            intruder.send(
                can.Message(arbitration_id=0x201, data=b"\xee" + bytes([i]), is_extended_id=False)
            )
            pc_bus.send(
                can.Message(arbitration_id=0x201, data=b"\x01" + bytes([i]), is_extended_id=False)
            )
            pub_foreign.put(b"foreign %d" % i)
            pub_plant.put(b"plant %d" % i)
        pub_marker.put(b"done")  # same session and lane: after every foreign sample above
        markers.wait_for(b"done")
        sensors.wait_for(b"plant %d" % (N - 1))
        frames = []
        while len([f for f in frames if f.data[0] == 0x01]) < N:
            msg = board_bus.recv(timeout=10.0)
            assert msg is not None, f"the boards got {len(frames)} frames, not the PC's {N}"
            frames.append(msg)
        while (msg := board_bus.recv(timeout=0.2)) is not None:
            frames.append(msg)
    finally:
        for b in (board_bus, pc_bus, intruder):
            b.shutdown()
        sub.undeclare()
        sub_marker.undeclare()
        for s in (boards, pc, plant, foreign):
            close_session(s)
    from_pc = [bytes(f.data) for f in frames if f.data[0] == 0x01]
    from_intruder = [bytes(f.data) for f in frames if f.data[0] == 0xEE]
    assert from_pc == [b"\x01" + bytes([i]) for i in range(N)]
    refused_commands = N - len(from_intruder)
    assert refused_commands == N, f"{len(from_intruder)} foreign commands reached the boards"
    assert [g for g in sensors.got if g.startswith(b"plant")] == [b"plant %d" % i for i in range(N)]
    refused_sensors = N - sum(g.startswith(b"foreign") for g in sensors.got)
    assert refused_sensors == N
    assert markers.got == [b"done"]  # the foreign session itself is connected and heard


def test_the_router_refuses_sessions_without_a_valid_login(
    router: tuple[str, AccessControlConfig], users_file: Path, tmp_path: Path
) -> None:
    ep, ac = router
    with pytest.raises(TransportError, match="cannot open a Zenoh session"):
        _client(ep, ac, None)  # no login at all
    wrong = tmp_path / "wrong.txt"
    wrong.write_text("pc:not-the-password\n")
    with pytest.raises(TransportError, match="cannot open a Zenoh session"):
        _client(ep, ac.model_copy(update={"users_file": str(wrong)}), "pc")
    close_session(_client(ep, ac, "pc"))  # the right one joins


def test_acl_rules_name_each_roles_user_and_guard_the_keys() -> None:
    ac = AccessControlConfig(
        enabled=True,
        users_file="u",
        users={"pc": "ctl"} | {r: r for r in ("plant", "boards", "supervisor")},
    )
    j = acl_json("coman", ac)
    subjects = {s["id"]: s.get("usernames") for s in j["subjects"]}
    assert subjects["role_pc"] == ["ctl"] and subjects["anyone"] is None
    rules = {r["id"]: r for r in j["rules"]}
    assert rules["commands_deny"]["key_exprs"] == ["hil/coman/can/**"]
    allowed = {tuple(p["subjects"]) for p in j["policies"] if p["rules"] == ["commands_allow"]}
    assert allowed == {("role_pc", "role_boards")}
    assert {tuple(p["subjects"]) for p in j["policies"] if p["rules"] == ["sensors_allow"]} == {
        ("role_plant",)
    }


def test_access_control_config_errors(users_file: Path) -> None:
    with pytest.raises(ValueError, match="users_file"):
        AccessControlConfig(enabled=True)
    with pytest.raises(ValueError, match="users"):
        AccessControlConfig.model_validate(
            {"enabled": True, "users_file": "x", "users": {"plnt": "a"}}
        )
    cfg = ZenohConfig(
        mode="client", connect=("tcp/127.0.0.1:1",), access_control=_ac(users_file), role="pc"
    )
    missing = users_file.with_name("none.txt")
    with pytest.raises(ConfigError, match=r"users_file: cannot read .*none\.txt"):
        build_config(cfg.model_copy(update={"access_control": _ac(missing)}))
    users_file.write_text("plant:x\n")
    with pytest.raises(ConfigError, match=r"has no line 'pc:<password>'"):
        build_config(cfg)


# ---------------------------------------------------------------- TLS


@pytest.fixture(scope="module")
def pki(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    good = make_certs(tmp_path_factory.mktemp("pki"), names=("router", "node"))["ca"].parent
    other = make_certs(tmp_path_factory.mktemp("other"), names=("node",))["ca"].parent
    return good, other


def _tls_router(good: Path) -> tuple[str, zenoh.Session]:
    ep = loopback_endpoint().replace("tcp/", "tls/")
    tls = TlsConfig(
        root_ca_certificate=str(good / "ca.pem"),
        listen_certificate=str(good / "router.pem"),
        listen_private_key=str(good / "router.key"),
    )
    return ep, open_session(ZenohConfig(mode="router", listen=(ep,), tls=tls))


def _tls_client(ep: str, ca: Path, cert_dir: Path | None, mtls: bool = True) -> zenoh.Session:
    files = {}
    if cert_dir is not None:
        files = {
            "connect_certificate": str(cert_dir / "node.pem"),
            "connect_private_key": str(cert_dir / "node.key"),
        }
    tls = TlsConfig(root_ca_certificate=str(ca), enable_mtls=mtls, **files)
    return open_session(
        ZenohConfig(mode="client", connect=(ep,), tls=tls), connect_timeout_s=JOIN_S
    )


def test_mtls_lets_in_the_sessions_with_the_cas_certificate_only(pki: tuple[Path, Path]) -> None:
    good, other = pki
    ep, router = _tls_router(good)
    try:
        a, b = _tls_client(ep, good / "ca.pem", good), _tls_client(ep, good / "ca.pem", good)
        inbox = Inbox()
        sub = a.declare_subscriber("hil/rig/plant/sensors", inbox.on)
        pub = b.declare_publisher("hil/rig/plant/sensors")
        wait_until_matched(pub, 10.0)
        pub.put(b"over tls")
        inbox.wait_for(b"over tls")
        sub.undeclare()
        for s in (a, b):
            close_session(s)
        refused = {
            "no certificate": (good / "ca.pem", None, False),
            "another CA's certificate": (good / "ca.pem", other, True),
            "another CA as root": (other / "ca.pem", good, True),
        }
        for why, (ca, certs, mtls) in refused.items():
            with pytest.raises(TransportError, match="cannot open a Zenoh session"):
                _tls_client(ep, ca, certs, mtls)
                pytest.fail(f"a session with {why} joined")
        plain = ZenohConfig(mode="client", connect=(ep.replace("tls/", "tcp/"),))
        with pytest.raises(TransportError):
            open_session(plain, connect_timeout_s=JOIN_S)  # plain TCP to the TLS port
    finally:
        close_session(router)


def test_tls_config_errors(pki: tuple[Path, Path]) -> None:
    good, _ = pki
    with pytest.raises(ValueError, match="connect_certificate and connect_private_key"):
        TlsConfig(root_ca_certificate="ca.pem", connect_certificate="a.pem")
    tls = TlsConfig(root_ca_certificate=str(good / "ca.pem"))
    with pytest.raises(ConfigError, match="listen_certificate"):
        build_config(ZenohConfig(mode="router", listen=("tls/127.0.0.1:1",), tls=tls))
    with pytest.raises(ConfigError, match="connect_certificate"):
        build_config(ZenohConfig(mode="client", connect=("tls/127.0.0.1:1",), tls=tls))


def test_each_node_process_logs_in_as_its_role() -> None:
    from hil.runtime.node_main import acl_role

    assert [acl_role(r) for r in ("plant", "boards", "boards/left_leg", "pc", "gateway")] == [
        "plant",
        "boards",
        "boards",
        "pc",
        "pc",  # an external PC's gateway holds the PC's CAN endpoints
    ]
    assert acl_role("telemetry") is None  # no login: the router refuses it


def test_hil_certs_refuses_a_name_that_is_not_a_file_name(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"--name '\.\./x'"):
        make_certs(tmp_path, names=("../x",))
