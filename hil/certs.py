"""``hil certs --out DIR``: a private CA and certificates for Zenoh's TLS links (``zenoh.tls``),
made with the ``openssl`` command-line tool (no extra Python package).

Writes ``ca.pem`` (the CA's certificate: every side's ``root_ca_certificate``), ``ca.key``
(keep it off the nodes) and, for each name, ``<name>.pem`` + ``<name>.key``: an EC P-256
certificate with common name ``<name>``, usable to listen (server) and to connect (client,
for mutual TLS), valid for the host names and addresses ``hosts`` (a session that connects
to ``tls/router:7447`` checks that the router's certificate names ``router``).
"""

from __future__ import annotations

import ipaddress
import shutil
import subprocess
from collections.abc import Sequence
from pathlib import Path

from bus.errors import ConfigError, HilError

DEFAULT_NAMES = ("router", "node")
DEFAULT_HOSTS = ("localhost", "127.0.0.1", "router")
"""Loopback and the compose files' router service; add a host's name or address to reach it."""


class CertificateError(HilError):
    """Certificates could not be made (no ``openssl``, or it failed)."""


def _openssl(*args: str) -> None:
    exe = shutil.which("openssl")
    if exe is None:
        raise CertificateError(
            "hil certs needs the openssl command-line tool (Debian/Ubuntu: apt install openssl)"
        )
    r = subprocess.run([exe, *args], capture_output=True, text=True)
    if r.returncode != 0:
        raise CertificateError(f"openssl {args[0]} failed: {r.stderr.strip()[-500:]}")


def _san(hosts: Sequence[str]) -> str:
    entries = []
    for h in hosts:
        try:
            ipaddress.ip_address(h)
            entries.append(f"IP:{h}")
        except ValueError:
            entries.append(f"DNS:{h}")
    return ",".join(entries)


def make_certs(
    out: Path,
    *,
    names: Sequence[str] = DEFAULT_NAMES,
    hosts: Sequence[str] = DEFAULT_HOSTS,
    days: int = 365,
    ca_name: str = "humanoid-hil CA",
) -> dict[str, Path]:
    """Make the CA and one certificate per name in ``out``; returns the files by name
    (``ca``, ``ca_key``, ``<name>``, ``<name>_key``). Existing files are overwritten."""
    if not names or not hosts:
        raise ConfigError("hil certs: give at least one --name and one --host")
    for n in names:
        if not n or "/" in n or n.startswith("."):
            raise ConfigError(f"hil certs: --name {n!r} is not usable as a file name")
    out.mkdir(parents=True, exist_ok=True)
    ca, ca_key = out / "ca.pem", out / "ca.key"
    ec = ("-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:P-256", "-nodes")
    _openssl(
        "req", "-x509", *ec, "-keyout", str(ca_key), "-out", str(ca),
        "-days", str(days), "-subj", f"/CN={ca_name}",
        "-addext", "basicConstraints=critical,CA:TRUE",
        "-addext", "keyUsage=critical,keyCertSign,cRLSign",
    )  # fmt: skip
    files = {"ca": ca, "ca_key": ca_key}
    ext = out / "leaf.ext"
    ext.write_text(
        f"subjectAltName={_san(hosts)}\nbasicConstraints=CA:FALSE\n"
        "keyUsage=digitalSignature,keyEncipherment\n"
        "extendedKeyUsage=serverAuth,clientAuth\n"
    )
    try:
        for n in names:
            cert, key, csr = out / f"{n}.pem", out / f"{n}.key", out / f"{n}.csr"
            _openssl(
                "req", *ec, "-keyout", str(key), "-out", str(csr), "-subj", f"/CN={n}"
            )  # fmt: skip
            _openssl(
                "x509", "-req", "-in", str(csr), "-CA", str(ca), "-CAkey", str(ca_key),
                "-CAcreateserial", "-out", str(cert), "-days", str(days),
                "-extfile", str(ext),
            )  # fmt: skip
            csr.unlink()
            files[n], files[f"{n}_key"] = cert, key
    finally:
        ext.unlink(missing_ok=True)
        (out / "ca.srl").unlink(missing_ok=True)
    for p in out.glob("*.key"):
        p.chmod(0o600)
    return files
