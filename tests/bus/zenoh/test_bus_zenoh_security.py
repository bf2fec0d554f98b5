"""Zenoh access control and TLS with real sessions on 127.0.0.1 (multicast scouting off):
the router refuses board commands, STATUS and sensor data from a session of another role or
of someone else (they reach no subscriber) while the PC's, the boards' and the plant's
arrive; sessions without a login, or without the right certificate, cannot join."""

from __future__ import annotations

import contextlib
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
from bus.zenoh.can_config import HilZenohConfigError, parse_settings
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


def _frame(tag: int, i: int, aid: int) -> can.Message:
    return can.Message(arbitration_id=aid, data=bytes([tag, i]), is_extended_id=False)


PC, ROGUE, INTRUDER, BOARDS, FORGER = 0x01, 0xBB, 0xEE, 0x51, 0xFF  # data[0]: who sent it


def test_only_the_pc_commands_the_boards_and_only_the_plant_publishes_sensors(
    router: tuple[str, AccessControlConfig],
) -> None:
    ep, ac = router
    boards, pc, plant, rogue = (_client(ep, ac, r) for r in ("boards", "pc", "plant", "boards"))
    foreign = _foreign(ep)
    opts = {"robot": ROBOT, "fd": False}
    board_bus = ZenohCanBus("rig", session=boards, node="boards", side="boards", **opts)
    pc_bus = ZenohCanBus("rig", session=pc, node="pc", **opts)
    # COMMAND frames on the PC's key from the boards' own user and from someone else
    spoofers = {
        ROGUE: ZenohCanBus("rig", session=rogue, node="rogue", side="pc", **opts),
        INTRUDER: ZenohCanBus("rig", session=foreign, node="intruder", **opts),
    }
    forger = ZenohCanBus("rig", session=foreign, node="forger", side="boards", **opts)
    sensors = Inbox()
    sub = boards.declare_subscriber(keys.plant_sensors(ROBOT), sensors.on)
    # an open key: each sender's last word, after its other samples (same session, lane)
    markers = {"boards": Inbox(), "pc": Inbox()}
    sub_markers = [s.declare_subscriber(keys.push(ROBOT), markers[w].on)
                   for w, s in (("boards", boards), ("pc", pc))]  # fmt: skip
    buses = [board_bus, pc_bus, *spoofers.values(), forger]
    try:
        for bus in (pc_bus, *spoofers.values(), forger):
            bus.wait_for_nodes(["boards"], 10.0)  # the spoofers see the boards, too
        board_bus.wait_for_nodes(["pc", "rogue"], 10.0)  # (the foreign tokens are refused)
        senders = {"plant": plant, "foreign": foreign, "pc": pc, "rogue": rogue}
        pub_sensors = {
            w: senders[w].declare_publisher(keys.plant_sensors(ROBOT))
            for w in ("plant", "foreign", "pc")
        }
        pub_marker = {
            w: senders[w].declare_publisher(keys.push(ROBOT)) for w in ("rogue", "foreign", "pc")
        }
        for p in (*pub_sensors.values(), *pub_marker.values()):
            wait_until_matched(p, 10.0)  # the boards' subscribers are known to every sender
        for i in range(N):  # COMMAND frames (function code 0x2, node 1), STATUS (0x1, node 1)
            for tag, bus in spoofers.items():
                bus.send(_frame(tag, i, 0x201))
            pc_bus.send(_frame(PC, i, 0x201))
            board_bus.send(_frame(BOARDS, i, 0x101))
            forger.send(_frame(FORGER, i, 0x101))
            for who, pub in pub_sensors.items():
                pub.put(b"%s %d" % (who.encode(), i))
        for who, pub in pub_marker.items():
            pub.put(b"done " + who.encode())
        for who in pub_marker:
            markers["boards"].wait_for(b"done " + who.encode())
        markers["pc"].wait_for(b"done foreign")  # after the forged STATUS
        sensors.wait_for(b"plant %d" % (N - 1))
        at_boards = _read_until(board_bus, PC)
        at_pc = _read_until(pc_bus, BOARDS)
    finally:
        for b in buses:
            b.shutdown()
        for sb in (sub, *sub_markers):
            sb.undeclare()
        for s in (boards, pc, plant, rogue, foreign):
            close_session(s)
    assert at_boards[PC] == [bytes([PC, i]) for i in range(N)]  # the PC commands the boards
    assert at_pc[BOARDS] == [bytes([BOARDS, i]) for i in range(N)]  # the boards' STATUS
    # refused = sent − arrived, per sender; a refused bus's batches never reach the boards
    refused = {tag: bus.frames_sent - len(at_boards.get(tag, [])) for tag, bus in spoofers.items()}
    assert refused == {ROGUE: N, INTRUDER: N}, refused
    assert set(board_bus.last_batch_seq) == {"pc"}  # (the boards' own batches stay local)
    assert forger.frames_sent - len(at_pc.get(FORGER, [])) == N  # forged STATUS: all refused
    assert set(pc_bus.last_batch_seq) == {"boards"}
    assert [g for g in sensors.got if g.startswith(b"plant")] == [b"plant %d" % i for i in range(N)]
    refused_sensors = {
        who: N - sum(g.startswith(who.encode() + b" ") for g in sensors.got)
        for who in ("foreign", "pc")
    }
    assert refused_sensors == {"foreign": N, "pc": N}  # another role is refused, too
    assert sorted(markers["boards"].got) == [b"done foreign", b"done pc", b"done rogue"]


def _read_until(bus: ZenohCanBus, tag: int) -> dict[int, list[bytes]]:
    """The frames ``bus`` receives, by sender tag, until all ``N`` of ``tag``'s have come,
    then whatever else follows within 0.2 s."""
    out: dict[int, list[bytes]] = {}
    while len(out.get(tag, [])) < N:
        msg = bus.recv(timeout=10.0)
        assert msg is not None, f"{bus.node} got {out}, not all {N} of 0x{tag:02x}"
        out.setdefault(msg.data[0], []).append(bytes(msg.data))
    while (msg := bus.recv(timeout=0.2)) is not None:
        out.setdefault(msg.data[0], []).append(bytes(msg.data))
    return out


def test_each_side_of_a_bus_publishes_on_its_own_key_and_hears_every_side() -> None:
    assert parse_settings({}, {}).side == "pc"  # a program of the user's is a controller
    assert parse_settings({"side": "Boards"}, {}).side == "boards"  # (as from a config file)
    assert parse_settings({}, {"HIL_ZENOH_SIDE": "boards"}).side == "boards"
    assert parse_settings({"side": "pc"}, {"HIL_ZENOH_SIDE": "boards"}).side == "pc"
    with pytest.raises(HilZenohConfigError, match=r"HIL_ZENOH_SIDE='board' is not a side"):
        parse_settings({}, {"HIL_ZENOH_SIDE": "board"})
    with pytest.raises(HilZenohConfigError, match=r"side='plant' is not a side .*'boards'"):
        ZenohCanBus("rig", zenoh_config=ZenohConfig(), side="plant")
    with open_pair_of_sides() as (board_bus, pc_bus, spy):
        assert board_bus.channel_info == "hil_zenoh hil/rig/can/rig/boards as boards"
        pc_bus.send(_frame(PC, 0, 0x201))
        board_bus.send(_frame(BOARDS, 0, 0x101))
        for bus, tag in ((board_bus, PC), (pc_bus, BOARDS)):
            msg = bus.recv(timeout=10.0)
            assert msg is not None and msg.data[0] == tag
        spy.wait_for(2)  # a capture on keys.can_all hears both sides, each on its key
        assert sorted(spy.keys) == ["hil/rig/can/rig/boards", "hil/rig/can/rig/pc"]


class KeySpy:
    """The keys of the samples on ``keys.can_all``."""

    def __init__(self) -> None:
        self.keys: list[str] = []
        self.cv = threading.Condition()

    def on(self, sample: zenoh.Sample) -> None:
        with self.cv:
            self.keys.append(str(sample.key_expr))
            self.cv.notify_all()

    def wait_for(self, n: int) -> None:
        with self.cv:
            assert self.cv.wait_for(lambda: len(self.keys) >= n, 10.0), self.keys


@contextlib.contextmanager
def open_pair_of_sides() -> Iterator[tuple[ZenohCanBus, ZenohCanBus, KeySpy]]:
    """A board host's bus and a controller's in two sessions, and a spy in a third."""
    ep = loopback_endpoint()
    a = open_session(ZenohConfig(listen=(ep,)))
    b, c = (open_session(ZenohConfig(connect=(ep,))) for _ in range(2))
    spy = KeySpy()
    sub = c.declare_subscriber(keys.can_all(ROBOT), spy.on)
    # declared after the subscriber: a session that sees the token has seen the subscriber
    token = c.liveliness().declare_token(keys.can_node(ROBOT, "rig", "spy"))
    board_bus = ZenohCanBus("rig", session=a, node="boards", side="boards", robot=ROBOT)
    pc_bus = ZenohCanBus("rig", session=b, node="pc", robot=ROBOT)
    try:
        board_bus.wait_for_nodes(["pc", "spy"], 10.0)
        pc_bus.wait_for_nodes(["boards", "spy"], 10.0)
        yield board_bus, pc_bus, spy
    finally:
        for bus in (board_bus, pc_bus):
            bus.shutdown()
        token.undeclare()
        sub.undeclare()
        for s in (a, b, c):
            close_session(s)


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
    assert rules["commands_allow"]["key_exprs"] == ["hil/coman/can/*/pc"]
    assert rules["status_allow"]["key_exprs"] == ["hil/coman/can/*/boards"]
    assert "hil/coman/can/**" in rules["guarded_deny"]["key_exprs"]  # no other key of a bus
    assert j["default_permission"] == "deny"  # a role's subject allows only its grants

    def granted(rule: str) -> set[tuple[str, ...]]:
        return {tuple(p["subjects"]) for p in j["policies"] if p["rules"] == [rule]}

    assert granted("commands_allow") == {("role_pc",)}
    assert granted("status_allow") == {("role_boards",)}
    assert granted("sensors_allow") == {("role_plant",)}
    anyone = [p["rules"] for p in j["policies"] if p["subjects"] == ["anyone"]]
    assert anyone == [["open_allow", "guarded_deny"]]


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
