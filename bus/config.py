"""Configuration models of the wires: CAN buses, links, Zenoh (and its security: access
control, TLS). Plain pydantic objects; files are read only by ``hil.config``.

Zenoh identity: a session of the project authenticates to the router with Zenoh's
user/password authentication (``transport/auth/usrpwd``) as the user of its *role*
(``plant``, ``boards``, ``pc``, ``supervisor``), and the router's access-control rules name
those users. Usernames work on ``tcp/`` and ``tls/`` links alike and tell apart sessions that
share one host and interface (an interface subject cannot: every node of ``hil up`` arrives
on ``lo``); certificate common names would need a certificate per node and mTLS."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator


class Frozen(BaseModel):
    """Base of every config model: immutable, unknown keys rejected."""

    model_config = ConfigDict(frozen=True, extra="forbid")


class LinkConfig(Frozen):
    """A one-way link in simulated time. A message sent at ``t`` is usable at the first
    receiver tick ``>= t + latency_ns + jitter`` (latency at least one receiver period)."""

    latency_ns: int = Field(1_000_000, ge=0, description="fixed one-way latency, ns")
    jitter_ns: int = Field(0, ge=0, description="uniform extra delay in [0, jitter_ns], seeded")
    loss_probability: float = Field(0.0, ge=0.0, lt=1.0, description="per-frame drop, counted")
    duplicate_probability: float = Field(
        0.0,
        ge=0.0,
        lt=1.0,
        description="per-frame duplication, counted: the copy arrives with the original "
        "(a retransmission after a lost acknowledgement)",
    )
    reorder_probability: float = Field(
        0.0,
        ge=0.0,
        lt=1.0,
        description="per-frame hold-back by reorder_delay_ns, counted: the frames sent after "
        "it overtake it",
    )
    reorder_delay_ns: int = Field(
        5_000_000, gt=0, description="extra delay of a reordered frame, ns"
    )

    @model_validator(mode="after")
    def _outcomes_fit(self) -> LinkConfig:
        total = self.loss_probability + self.duplicate_probability + self.reorder_probability
        if total >= 1.0:
            raise ValueError(
                f"loss_probability + duplicate_probability + reorder_probability = {total:g} "
                "must be below 1 (each frame gets at most one of the three)"
            )
        return self


class CanBusConfig(Frozen):
    """One CAN bus. ``fd``: CAN FD with bit-rate switch, else classic CAN 2.0A."""

    name: str = Field(pattern=r"^[a-z][a-z0-9_]*$")
    interface: Literal["virtual", "memory", "hil_zenoh", "socketcan"] | None = Field(
        None,
        description="python-can transport; None: the runtime's own (memory in-process, "
        "hil_zenoh across processes), or python-can's virtual bus for open_can_bus alone",
    )
    channel: str | None = Field(None, description="python-can channel; default: the bus name")
    fd: bool = True
    arbitration_bitrate: int = Field(1_000_000, gt=0)
    data_bitrate: int = Field(5_000_000, gt=0)
    cycle_hz: float = Field(1000.0, gt=0)
    pc_link: LinkConfig = Field(
        default_factory=LinkConfig,
        description="extra PC<->bus delay each way (the paper's PC link: 7.5 ms each way)",
    )


AclRole = Literal["plant", "boards", "pc", "supervisor"]
ACL_ROLES: tuple[AclRole, ...] = ("plant", "boards", "pc", "supervisor")
"""The roles a session can have (an external PC's gateway is the ``pc``)."""


class AccessControlConfig(Frozen):
    """``zenoh.access_control``: the router admits only sessions that log in as a user of
    ``users_file`` and lets each role publish only its own keys (:data:`bus.zenoh.security.
    GRANTS`: board commands, the PC's side of each CAN bus, only ``pc``; STATUS, the boards'
    side, only ``boards``; sensor data only ``plant``; voltages only ``boards``; the clock
    only ``supervisor``). Enforced by the router: the nodes must join one
    (``deploy.router`` or ``hil router --config``)."""

    enabled: bool = False
    users_file: str | None = Field(
        None,
        description="Zenoh's usrpwd dictionary: one 'user:password' line per user. The "
        "router reads every line; a node reads the line of its own user (a host may hold "
        "only its own line). Relative paths: to the scenario file",
    )
    users: dict[AclRole, str] = Field(
        default_factory=lambda: dict[AclRole, str]((r, r) for r in ACL_ROLES),
        description="the username of each role (default: the role's name)",
    )

    @model_validator(mode="after")
    def _complete(self) -> AccessControlConfig:
        if self.enabled and self.users_file is None:
            raise ValueError("users_file: access control needs the users' 'user:password' file")
        missing = [r for r in ACL_ROLES if r not in self.users]
        if missing:
            raise ValueError(f"users: no username for role(s) {missing}")
        for role, user in self.users.items():
            if not user or ":" in user or user != user.strip():
                raise ValueError(f"users.{role}: {user!r} is not a username (no ':', no spaces)")
        return self


class TlsConfig(Frozen):
    """``zenoh.tls``: Zenoh's ``transport/link/tls`` settings, for ``tls/<host>:<port>``
    endpoints (PEM files; relative paths: to the scenario file). A listener (the router)
    needs ``listen_certificate`` + ``listen_private_key``; with ``enable_mtls`` every side
    also proves itself: a connecting session gives ``connect_certificate`` +
    ``connect_private_key``, signed by ``root_ca_certificate`` (sessions without one, or with
    one of another CA, cannot join)."""

    root_ca_certificate: str = Field(description="the CA that signed the peers' certificates")
    listen_certificate: str | None = None
    listen_private_key: str | None = None
    connect_certificate: str | None = None
    connect_private_key: str | None = None
    enable_mtls: bool = True
    verify_name_on_connect: bool = Field(
        True, description="the listener's certificate must name the host connected to"
    )

    @model_validator(mode="after")
    def _pairs(self) -> TlsConfig:
        for side in ("listen", "connect"):
            cert = getattr(self, f"{side}_certificate")
            key = getattr(self, f"{side}_private_key")
            if (cert is None) != (key is None):
                raise ValueError(f"{side}_certificate and {side}_private_key: give both or neither")
        return self

    def files(self) -> dict[str, str]:
        """The fields that name a file, with their paths."""
        return {
            k: v
            for k, v in self.model_dump().items()
            if isinstance(v, str) and k not in ("enable_mtls", "verify_name_on_connect")
        }


class ZenohConfig(Frozen):
    """Zenoh session settings. Multicast scouting is always off; peers are explicit. A
    ``router`` session (``hil router``) relays for the clients and peers connected to it."""

    mode: Literal["peer", "client", "router"] = "peer"
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    robot: str = Field("rig", pattern=r"^[a-z][a-z0-9_]*$")
    access_control: AccessControlConfig = Field(default_factory=AccessControlConfig)
    tls: TlsConfig | None = None
    role: AclRole | None = Field(
        None,
        description="set by the runtime, not in a file: the role this session logs in as "
        "when access control is on (None: no login; the router refuses such a session)",
    )
