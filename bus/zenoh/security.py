"""Zenoh's security settings for a :class:`~bus.config.ZenohConfig`: the router's access
control, each session's login, TLS on the links. Keys and values are Zenoh 1.x's own
(``access_control``, ``transport/auth/usrpwd``, ``transport/link/tls``; checked against the
installed zenoh by the tests in ``tests/bus/zenoh/test_bus_zenoh_security.py``).

Access control (``zenoh.access_control.enabled``), enforced by the router on what arrives
from each session (``ingress``):

* the router admits only sessions that log in with a user and password of ``users_file``
  (Zenoh refuses the others when they open: "Unable to connect");
* every key is open to every admitted session except the keys of :data:`GRANTS`: there only
  the roles named may ``put`` (or ``delete``, or declare liveliness tokens); a put of anyone
  else is dropped at the router and reaches no subscriber.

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
    # the CAN buses: the PC's commands (and the boards' STATUS: one shared wire per bus)
    ("commands", ("can/**",), ("pc", "boards")),
    ("sensors", ("plant/sensors", "imu", "ft/**", "truth/**", "clock/tick"), ("plant",)),
    ("voltages", ("plant/voltages/**",), ("boards",)),
    ("clock", ("clock",), ("supervisor",)),
    ("acks", ("ack/**",), ACL_ROLES),  # trace chunks and acknowledgements
)
"""(name, keys under ``hil/<robot>/``, the roles that alone may publish there)."""

GUARDED_MESSAGES = ("put", "delete", "liveliness_token")
"""What only the granted roles may send on a guarded key (declaring a subscriber stays open)."""


def acl_json(robot: str, ac: AccessControlConfig) -> dict[str, Any]:
    """The router's ``access_control`` section: default allow; for each grant, a deny rule
    for every session and an allow rule for the granted roles' users. Zenoh decides per
    session subject: a deny of one subject is overruled by an allow of another subject the
    session also matches (authorization.rs, ``policy_decision_point`` and ``action``)."""
    prefix = keys.root(robot)
    rules: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    subjects: list[dict[str, Any]] = [{"id": "anyone"}]  # no property: every session
    subjects += [{"id": f"role_{r}", "usernames": [ac.users[r]]} for r in ACL_ROLES]
    for name, suffixes, roles in GRANTS:
        key_exprs = [f"{prefix}/{s}" for s in suffixes]
        for permission in ("deny", "allow"):
            rules.append(
                {
                    "id": f"{name}_{permission}",
                    "messages": list(GUARDED_MESSAGES),
                    "flows": ["ingress"],
                    "permission": permission,
                    "key_exprs": key_exprs,
                }
            )
        policies.append({"rules": [f"{name}_deny"], "subjects": ["anyone"]})
        policies.append({"rules": [f"{name}_allow"], "subjects": [f"role_{r}" for r in roles]})
    return {
        "enabled": True,
        "default_permission": "allow",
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
