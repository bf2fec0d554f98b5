"""Zenoh's security settings for a :class:`~bus.config.ZenohConfig`: the router's access
control, each session's login, TLS on the links. Keys and values are Zenoh 1.x's own
(``access_control``, ``transport/auth/usrpwd``, ``transport/link/tls``; checked against the
installed zenoh by the tests in ``tests/bus/zenoh/test_bus_zenoh_security.py``).

Access control (``zenoh.access_control.enabled``), enforced by the router on what arrives
from each session (``ingress``):

* the router admits only sessions that log in with a user and password of ``users_file``
  (Zenoh refuses the others when they open: "Unable to connect");
* every key is open to every admitted session except the keys of :data:`GRANTS` and every
  other key of the CAN buses (:data:`CLOSED`): there only the roles a grant names may
  ``put`` (or ``delete``, or declare liveliness tokens); a put of anyone else, a session of
  another role included, is dropped at the router and reaches no subscriber.

Each side of a CAN bus publishes on its own key (:func:`bus.keys.can_side`), so the boards
cannot send what only the PC may: COMMAND frames reach the boards from the ``pc`` user only.

Zenoh keeps no count of the messages its access control drops (the ``stats`` feature is
not in the Python wheel): a denied put is not an error for its sender. The project counts
what it can observe: what arrived (see the README, "Access control").
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from bus import keys
from bus.config import ACL_ROLES, AccessControlConfig, AclRole, ZenohConfig
from bus.errors import ConfigError

Insert = Callable[[str, object], None]

GRANTS: tuple[tuple[str, tuple[str, ...], tuple[AclRole, ...]], ...] = (
    ("commands", ("can/*/pc",), ("pc",)),  # the controller's side of every CAN bus
    ("status", ("can/*/boards",), ("boards",)),  # the board hosts' side
    ("can_nodes", ("can/*/nodes/*",), ("pc", "boards")),  # who is on a bus (liveliness)
    ("sensors", ("plant/sensors", "imu", "ft/**", "truth/**", "clock/tick"), ("plant",)),
    ("voltages", ("plant/voltages/**",), ("boards",)),
    ("clock", ("clock",), ("supervisor",)),
    ("acks", ("ack/**",), ACL_ROLES),  # trace chunks and acknowledgements
)
"""(name, keys under ``hil/<robot>/``, the roles that alone may publish there)."""

CLOSED = ("can/**",)
"""Keys under ``hil/<robot>/`` where no one may publish but as a grant says (a bus hears
every key ``can/<bus>/*``: none but its sides' may carry frames)."""

GUARDED_MESSAGES = ("put", "delete", "liveliness_token")
"""What only the granted roles may send on a guarded key (declaring a subscriber stays open)."""

ALL_MESSAGES = (
    *GUARDED_MESSAGES, "declare_subscriber", "query", "declare_queryable", "reply",
    "declare_liveliness_subscriber", "liveliness_query",
)  # fmt: skip
"""Every kind of message Zenoh's access control filters."""


def acl_json(robot: str, ac: AccessControlConfig) -> dict[str, Any]:
    """The router's ``access_control`` section. Zenoh decides per session subject and lets a
    message through when one subject of the session allows it (authorization.rs,
    ``policy_decision_point`` and ``action``); by default it denies. Every session (subject
    ``anyone``) may send everything everywhere but the guarded messages on the guarded keys;
    a role's user may also send those on the keys granted to the role (and on no other
    role's: with default allow a role's own subject would let them through)."""
    prefix = keys.root(robot)

    def rule(rid: str, permission: str, suffixes: tuple[str, ...]) -> dict[str, Any]:
        """Guarded messages arriving on ``hil/<robot>/<suffix>``."""
        return {
            "id": rid,
            "messages": list(GUARDED_MESSAGES),
            "flows": ["ingress"],
            "permission": permission,
            "key_exprs": [f"{prefix}/{s}" for s in suffixes],
        }

    guarded = tuple(k for _, suffixes, _ in GRANTS for k in suffixes) + CLOSED
    open_allow = {
        "id": "open_allow",
        "messages": list(ALL_MESSAGES),
        "flows": ["ingress", "egress"],
        "permission": "allow",
        "key_exprs": ["**"],
    }
    rules = [open_allow, rule("guarded_deny", "deny", guarded)]
    subjects: list[dict[str, Any]] = [{"id": "anyone"}]  # no property: every session
    subjects += [{"id": f"role_{r}", "usernames": [ac.users[r]]} for r in ACL_ROLES]
    policies: list[dict[str, Any]] = [
        {"rules": ["open_allow", "guarded_deny"], "subjects": ["anyone"]}
    ]
    for name, suffixes, roles in GRANTS:
        rules.append(rule(f"{name}_allow", "allow", suffixes))
        policies.append({"rules": [f"{name}_allow"], "subjects": [f"role_{r}" for r in roles]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def password_of(users_file: str, user: str) -> str:
    """``user``'s password from a ``user:password`` file. ConfigError naming the file."""
    try:
        lines = Path(users_file).read_text().splitlines()
    except OSError as e:
        raise ConfigError(
            f"zenoh.access_control.users_file: cannot read {users_file} ({e.strerror})"
        ) from e
    for line in lines:
        name, sep, password = line.partition(":")
        if sep and name == user:
            return password
    raise ConfigError(
        f"zenoh.access_control.users_file: {users_file} has no line '{user}:<password>' "
        "(the user of this node's role)"
    )


def apply_security(cfg: ZenohConfig, insert: Insert) -> None:
    """Add ``cfg``'s access control (router: the dictionary and the rules; other sessions:
    the login of ``cfg.role``) and TLS settings through ``insert(key, value)``."""
    ac = cfg.access_control
    if ac.enabled:
        assert ac.users_file is not None  # AccessControlConfig's validator
        if cfg.mode == "router":
            insert("transport/auth/usrpwd/dictionary_file", ac.users_file)
            insert("access_control", acl_json(cfg.robot, ac))
        elif cfg.role is not None:
            user = ac.users[cfg.role]
            insert("transport/auth/usrpwd/user", user)
            insert("transport/auth/usrpwd/password", password_of(ac.users_file, user))
    if cfg.tls is not None:
        check_tls_sides(cfg)
        for k, v in cfg.tls.model_dump().items():
            if v is not None:
                insert(f"transport/link/tls/{k}", v)


def check_tls_sides(cfg: ZenohConfig) -> None:
    """ConfigError when a ``tls/`` endpoint lacks the certificate its side needs."""
    tls = cfg.tls
    assert tls is not None
    if any(e.startswith("tls/") for e in cfg.listen) and tls.listen_certificate is None:
        raise ConfigError(
            "zenoh.tls.listen_certificate (and listen_private_key): a session listening on a "
            "tls/ endpoint needs its certificate"
        )
    if (
        tls.enable_mtls
        and any(e.startswith("tls/") for e in cfg.connect)
        and tls.connect_certificate is None
    ):
        raise ConfigError(
            "zenoh.tls.connect_certificate (and connect_private_key): with enable_mtls a "
            "session connecting to a tls/ endpoint needs its own certificate"
        )


def check_router_enforces(cfg: ZenohConfig, where: str) -> None:
    """ConfigError unless a session with access control on goes through a router (only a
    router enforces the rules; a peer mesh would bypass them)."""
    if cfg.access_control.enabled and cfg.mode == "peer":
        raise ConfigError(
            f"{where}: zenoh.access_control is enforced by a Zenoh router: set deploy.router "
            "(hil up) or run `hil router --config CONFIG` and the nodes with "
            "`--connect <router> --client`"
        )
