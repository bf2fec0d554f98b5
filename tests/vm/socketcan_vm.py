"""Run a host command inside a throw-away Linux VM that has SocketCAN and ``vcan0`` (stdlib only).

The host kernel may lack AF_CAN; this boots the Debian kernel ``make socketcan-vm`` unpacked
under ``out/vm/`` in ``qemu-system-x86_64`` with a busybox initramfs (``initramfs.py``,
``init.sh``). The host's ``/`` is shared read-only (virtfs tag ``hostroot``) and the command
runs chrooted into it, so the project's own ``.venv`` works unchanged; ``/tmp`` in the VM is
a tmpfs, nothing is written to the host but the run's output directory (tag ``vmout``,
``out/vm/runs/<id>/``, removed after the result is read).

From pytest: ``vm_status()`` (can it run, and the reason if not), ``run_in_vm(cmd, cwd)``.
From a shell: ``python tests/vm/socketcan_vm.py [--cwd DIR] [--accel kvm|tcg] -- CMD...``
(exit status = the command's), ``--status``, ``--probe-kvm`` (boots once with KVM and caches
whether that works in ``out/vm/kvm-probe``; without a cached success the VM uses TCG).
"""

from __future__ import annotations

import argparse
import fcntl
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
VM_DIR = REPO / "out" / "vm"
QEMU = "qemu-system-x86_64"
KVM_GET_API_VERSION = 0xAE00
KVM_PROBE_TIMEOUT_S = 60.0  # a working KVM boots the probe in a few seconds
DEFAULT_PATH = "/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin"


class VmError(RuntimeError):
    """The VM could not run the command (not prepared, no qemu, boot failed, timed out)."""


@dataclass(frozen=True)
class VmResult:
    """A command's exit status, its combined stdout+stderr, and the boot time.

    ``boot_s``: wall-clock seconds from starting qemu to the VM being ready to run the
    command (modules loaded, shares mounted, ``vcan0`` up).
    """

    returncode: int
    output: str
    boot_s: float


def _kvm_opens() -> tuple[bool, str]:
    """Whether /dev/kvm opens and answers KVM_GET_API_VERSION."""
    try:
        fd = os.open("/dev/kvm", os.O_RDWR | os.O_CLOEXEC)
    except OSError as e:
        return False, f"/dev/kvm: {e.strerror}"
    try:
        version = fcntl.ioctl(fd, KVM_GET_API_VERSION)
    except OSError as e:
        return False, f"/dev/kvm: KVM_GET_API_VERSION failed: {e.strerror}"
    finally:
        os.close(fd)
    return True, f"/dev/kvm API {version}"


def pick_accel(vm_dir: Path = VM_DIR) -> tuple[str, str]:
    """``("kvm" | "tcg", why)``: KVM only when ``--probe-kvm`` recorded that it boots here."""
    ok, why = _kvm_opens()
    if not ok:
        return "tcg", f"{why}: using TCG (slow)"
    probe = vm_dir / "kvm-probe"
    if not probe.exists():
        return "tcg", "KVM not probed (`make socketcan-vm` probes it): using TCG (slow)"
    verdict = probe.read_text().strip()
    if verdict == "ok":
        return "kvm", why
    return "tcg", f"KVM probe failed ({verdict}): using TCG (slow)"


def vm_status(vm_dir: Path = VM_DIR) -> tuple[bool, str]:
    """``(can_run, reason)``; the reason also names the accelerator that will be used."""
    if shutil.which(QEMU) is None:
        return False, f"no {QEMU} (run `make socketcan-vm` as root: apt-get qemu-system-x86)"
    for name in ("vmlinuz", "initramfs.gz"):
        if not (vm_dir / name).exists():
            return False, f"no {vm_dir / name} (run `make socketcan-vm`)"
    accel, why = pick_accel(vm_dir)
    return True, f"{accel}: {why}"


def _under_tmp(cwd: str) -> list[str]:
    """The entries of the host's ``/tmp`` the job needs visible in the VM's own (tmpfs)
    ``/tmp``: the top-level names holding ``cwd`` and this interpreter, where they are
    under ``/tmp`` (a checkout cloned there, its ``.venv``)."""
    names = []
    for path in (Path(cwd).resolve(), Path(sys.executable).absolute()):
        parts = path.parts
        if len(parts) > 2 and parts[1] == "tmp" and parts[2] not in names:
            names.append(parts[2])
    return names


def _job_script(command: str, cwd: str, env: dict[str, str] | None) -> str:
    """The shell script the VM runs chrooted into the host's root."""
    values = {"PATH": DEFAULT_PATH, "HOME": "/tmp", "LANG": "C.UTF-8"}
    values.update(env or {})
    lines = [f"export {k}={shlex.quote(v)}" for k, v in values.items()]
    lines += [f"cd {shlex.quote(cwd)} || exit 125", command, ""]
    return "\n".join(lines)


def qemu_argv(run_dir: Path, accel: str, vm_dir: Path = VM_DIR) -> list[str]:
    """The qemu command line for one run (output share = ``run_dir``)."""
    accel_args = (
        ["-enable-kvm", "-cpu", "host"] if accel == "kvm" else ["-accel", "tcg", "-cpu", "max"]
    )
    return [
        QEMU,
        *accel_args,
        *("-m", "2048", "-smp", "2", "-nographic", "-nodefaults", "-serial", "stdio"),
        "-no-reboot",
        *("-kernel", str(vm_dir / "vmlinuz"), "-initrd", str(vm_dir / "initramfs.gz")),
        *("-append", "console=ttyS0 quiet loglevel=3 panic=-1"),
        "-virtfs",
        "local,path=/,mount_tag=hostroot,security_model=none,readonly=on,multidevs=remap",
        "-virtfs",
        f"local,path={run_dir},mount_tag=vmout,security_model=none",
    ]


def run_in_vm(
    command: str,
    cwd: str,
    timeout_s: float = 600,
    env: dict[str, str] | None = None,
    accel: str | None = None,
    vm_dir: Path = VM_DIR,
) -> VmResult:
    """Boot the VM, run ``command`` (``/bin/sh`` syntax) in ``cwd`` of the host's tree.

    ``env`` adds to / overrides PATH, HOME=/tmp and LANG. ``accel`` None picks KVM or TCG
    (``pick_accel``). Raises VmError when the VM is not prepared, does not finish within
    ``timeout_s`` or powers off without an exit status (its console tail in the message).
    """
    ok, why = vm_status(vm_dir)
    if not ok:
        raise VmError(why)
    accel = accel or pick_accel(vm_dir)[0]
    runs = vm_dir / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    run_dir = Path(tempfile.mkdtemp(prefix="run-", dir=runs))
    try:
        (run_dir / "job.sh").write_text(_job_script(command, cwd, env))
        (run_dir / "tmp_binds").write_text("".join(f"{n}\n" for n in _under_tmp(cwd)))
        return _boot(run_dir, accel, timeout_s, vm_dir)
    finally:
        shutil.rmtree(run_dir, ignore_errors=True)


def _boot(run_dir: Path, accel: str, timeout_s: float, vm_dir: Path) -> VmResult:
    console: list[str] = []
    ready_at: list[float] = []
    start = time.monotonic()
    proc = subprocess.Popen(
        qemu_argv(run_dir, accel, vm_dir),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )

    def read_console() -> None:
        assert proc.stdout is not None
        for raw in proc.stdout:
            line = raw.decode(errors="replace").rstrip()
            if "HILVM-READY" in line and not ready_at:
                ready_at.append(time.monotonic() - start)
            console.append(line)

    reader = threading.Thread(target=read_console, daemon=True)
    reader.start()
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired as timeout:
        tail = "\n".join(console[-20:])
        raise VmError(
            f"VM ({accel}) did not finish within {timeout_s} s; console:\n{tail}"
        ) from timeout
    finally:
        if proc.poll() is None:  # timed out or interrupted: never leave qemu running
            proc.kill()
            proc.wait()
    reader.join(5)
    rc_file = run_dir / "rc"
    if not rc_file.exists():
        error = (run_dir / "error").read_text() if (run_dir / "error").exists() else ""
        tail = "\n".join(console[-20:])
        raise VmError(
            f"VM ({accel}) stopped (qemu exit {proc.returncode}) without running the command"
            f"{': ' + error.strip() if error else ''}; console:\n{tail}"
        )
    output = (run_dir / "output").read_text(errors="replace")
    return VmResult(int(rc_file.read_text()), output, ready_at[0] if ready_at else float("nan"))


def probe_kvm(vm_dir: Path = VM_DIR) -> str:
    """Boot once with KVM running ``true``; record ``ok`` or why not in ``out/vm/kvm-probe``."""
    ok, why = _kvm_opens()
    if not ok:
        verdict = why
    else:
        try:
            result = run_in_vm("true", "/", KVM_PROBE_TIMEOUT_S, accel="kvm", vm_dir=vm_dir)
            verdict = "ok" if result.returncode == 0 else f"probe exited {result.returncode}"
        except VmError as e:
            verdict = str(e).split("; console:")[0]
    (vm_dir / "kvm-probe").write_text(verdict + "\n")
    return verdict


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cwd", default=os.getcwd())
    parser.add_argument("--vm-dir", type=Path, default=VM_DIR, help="what make socketcan-vm made")
    parser.add_argument("--timeout", type=float, default=600)
    parser.add_argument("--accel", choices=("kvm", "tcg"))
    parser.add_argument("--env", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--status", action="store_true", help="say whether the VM can run")
    parser.add_argument("--probe-kvm", action="store_true", help="boot once with KVM, cache")
    parser.add_argument("command", nargs="*", help="after --: the command and its arguments")
    args = parser.parse_args(argv)
    if args.status:
        ok, why = vm_status(args.vm_dir)
        print(("ready: " if ok else "not ready: ") + why)
        return 0 if ok else 1
    if args.probe_kvm:
        print("kvm probe:", probe_kvm(args.vm_dir))
        return 0
    if not args.command:
        parser.error("no command (python tests/vm/socketcan_vm.py -- CMD...)")
    env = dict(item.split("=", 1) for item in args.env)
    try:
        command = shlex.join(args.command)
        result = run_in_vm(command, args.cwd, args.timeout, env, args.accel, args.vm_dir)
    except VmError as e:
        print(f"socketcan_vm: {e}", file=sys.stderr)
        return 2
    sys.stdout.write(result.output)
    print(f"socketcan_vm: boot {result.boot_s:.2f} s, exit {result.returncode}", file=sys.stderr)
    return result.returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
