"""Build the SocketCAN smoke-test VM's initramfs (stdlib only).

Input: a Debian kernel package and busybox-static unpacked (``dpkg-deb -x``) into one
directory ``ROOT`` (``ROOT/lib/modules/<kver>/``, ``ROOT/bin/busybox``). Output: a gzip'd
cpio (newc) archive holding busybox, the kernel modules the VM needs (virtio PCI, 9p over
virtio, CAN raw + vcan) with their dependencies, in load order, and ``/init``
(``init.sh`` beside this file).

Dependencies come from ``modules.dep`` when the unpacked kernel has one (a package unpacked
without ``depmod`` has none), else from each module's own ``.modinfo`` ``depends=`` field.
Modules compressed as ``.ko.xz`` are decompressed (``lzma``), ``.ko.zst`` through the
``zstd`` program. The archive is byte-for-byte reproducible (fixed mtimes, sorted entries).

Usage: ``python3 tests/vm/initramfs.py ROOT KVER OUT.gz``
"""

from __future__ import annotations

import gzip
import lzma
import struct
import subprocess
import sys
from pathlib import Path

# what the VM needs; dependencies are added from the kernel's own metadata
WANTED = (
    "virtio_pci",
    "9pnet_virtio",
    "9p",
    "can",
    "can-raw",
    "vcan",
)
KO_SUFFIXES = (".ko", ".ko.xz", ".ko.zst", ".ko.gz")
INIT = Path(__file__).with_name("init.sh")


def _name(path: str) -> str:
    """Module name of a path as modprobe sees it: basename, no suffix, ``_`` for ``-``."""
    base = path.rsplit("/", 1)[-1]
    for suffix in KO_SUFFIXES:
        if base.endswith(suffix):
            base = base[: -len(suffix)]
            break
    return base.replace("-", "_")


def read_ko(path: Path) -> bytes:
    """The uncompressed bytes of a kernel module file."""
    data = path.read_bytes()
    if path.name.endswith(".xz"):
        return lzma.decompress(data)
    if path.name.endswith(".gz"):
        return gzip.decompress(data)
    if path.name.endswith(".zst"):
        return subprocess.run(["zstd", "-dc", str(path)], check=True, capture_output=True).stdout
    return data


def modinfo_depends(elf: bytes) -> list[str]:
    """The ``depends=`` names from an ELF64 module's ``.modinfo`` section."""
    if elf[:4] != b"\x7fELF" or elf[4] != 2:
        raise ValueError("not an ELF64 kernel module")
    shoff = struct.unpack_from("<Q", elf, 0x28)[0]
    shentsize, shnum, shstrndx = struct.unpack_from("<HHH", elf, 0x3A)

    def section(i: int) -> tuple[int, int, int]:
        name, _t, _f, _a, off, size = struct.unpack_from("<IIQQQQ", elf, shoff + i * shentsize)
        return name, off, size

    _, stroff, _ = section(shstrndx)
    for i in range(shnum):
        name, off, size = section(i)
        end = elf.index(b"\0", stroff + name)
        if elf[stroff + name : end] == b".modinfo":
            for entry in elf[off : off + size].split(b"\0"):
                if entry.startswith(b"depends="):
                    return [d for d in entry[8:].decode().split(",") if d]
            return []
    raise ValueError("module has no .modinfo section")


def resolve(moddir: Path, wanted: tuple[str, ...]) -> list[Path]:
    """The module files to load for ``wanted``, dependencies first.

    Modules built into the kernel (``modules.builtin``) are skipped; a wanted module that
    is neither a file nor built in is an error naming it.
    """
    files = {_name(str(p)): p for p in moddir.rglob("*.ko*") if p.name.endswith(KO_SUFFIXES)}
    builtin = set()
    if (moddir / "modules.builtin").exists():
        builtin = {_name(line) for line in (moddir / "modules.builtin").read_text().split()}
    dep_table: dict[str, list[str]] = {}
    if (moddir / "modules.dep").exists():
        for line in (moddir / "modules.dep").read_text().splitlines():
            head, _, tail = line.partition(":")
            dep_table[_name(head)] = [_name(d) for d in tail.split()]

    order: list[Path] = []
    seen: set[str] = set()

    def visit(name: str) -> None:
        name = name.replace("-", "_")
        if name in seen:
            return
        seen.add(name)
        if name not in files:
            if name in builtin:
                return
            raise SystemExit(f"initramfs: module {name!r} is neither in {moddir} nor built in")
        deps = dep_table.get(name)
        if deps is None:
            deps = modinfo_depends(read_ko(files[name]))
        for dep in deps:
            visit(dep)
        order.append(files[name])

    for name in wanted:
        visit(name)
    return order


def _cpio_entry(name: str, mode: int, data: bytes = b"", ino: int = 0) -> bytes:
    """One cpio newc record (header, NUL-padded name, data padded to 4 bytes)."""
    fields = (ino, mode, 0, 0, 1, 0, len(data), 0, 0, 0, 0, len(name) + 1, 0)
    header = b"070701" + b"".join(b"%08X" % f for f in fields)
    out = header + name.encode() + b"\0"
    out += b"\0" * (-len(out) % 4)
    return out + data + b"\0" * (-len(data) % 4)


def build(root: Path, kver: str, dest: Path) -> list[str]:
    """Write the initramfs to ``dest``; returns the module names in load order."""
    moddir = root / "lib" / "modules" / kver
    modules = resolve(moddir, WANTED)
    entries: list[tuple[str, int, bytes]] = []
    for d in ("bin", "dev", "proc", "sys", "tmp", "host", "out", "lib", "lib/modules"):
        entries.append((d, 0o040755, b""))
    entries.append(("bin/busybox", 0o100755, (root / "bin" / "busybox").read_bytes()))
    entries.append(("bin/sh", 0o120777, b"busybox"))
    entries.append(("init", 0o100755, INIT.read_bytes()))
    names = []
    for path in modules:
        base = path.name
        for suffix in (".xz", ".zst", ".gz"):
            base = base.removesuffix(suffix)
        entries.append((f"lib/modules/{base}", 0o100644, read_ko(path)))
        names.append(base)
    entries.append(("lib/modules/load-order", 0o100644, ("\n".join(names) + "\n").encode()))
    body = b"".join(_cpio_entry(n, m, d, i + 1) for i, (n, m, d) in enumerate(entries))
    body += _cpio_entry("TRAILER!!!", 0)
    tmp = dest.with_suffix(".tmp")
    tmp.write_bytes(gzip.compress(body, compresslevel=6, mtime=0))
    tmp.replace(dest)
    return names


if __name__ == "__main__":
    if len(sys.argv) != 4:
        raise SystemExit("usage: initramfs.py ROOT KVER OUT.gz")
    loaded = build(Path(sys.argv[1]), sys.argv[2], Path(sys.argv[3]))
    print("initramfs:", sys.argv[3], "modules:", " ".join(loaded))
