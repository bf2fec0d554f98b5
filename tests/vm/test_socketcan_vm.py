"""python-can's SocketCAN interface against a real Linux kernel's vcan0, in a VM.

The host kernel may lack AF_CAN; ``make socketcan-vm`` prepares a Debian kernel VM
(``socketcan_vm.py``) and this test skips, saying why, where it cannot run.
"""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

import pytest
import socketcan_vm

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_the_gateway_carries_a_bus_to_a_real_kernels_vcan0() -> None:
    """``pc.socketcan`` for real: the gateway's outside bus on the VM kernel's ``vcan0``
    (``gateway_check.py``): a program's command reaches the boards stamped with its tick, a
    board's STATUS reaches the program, nothing rejected or failed; ``vcan9`` is refused."""
    ok, why = socketcan_vm.vm_status()
    if not ok:
        pytest.skip(why)
    script = Path(__file__).with_name("gateway_check.py")
    command = f"{shlex.quote(sys.executable)} {shlex.quote(str(script))}"
    result = socketcan_vm.run_in_vm(command, cwd=str(REPO), timeout_s=900)
    assert result.returncode == 0, result.output
    lines = {ln.split(" ", 1)[0]: ln for ln in result.output.splitlines() if ln[:1].isupper()}
    assert lines.get("BOARDS_GOT") == "BOARDS_GOT [('0x301', 0, '0001020304050607')]", result.output
    want = "PROGRAM_GOT ('0x181', True, '000102030405060708090a0b0c0d0e0f10111213')"
    assert lines.get("PROGRAM_GOT") == want, result.output
    assert lines.get("COUNTS") == "COUNTS 1 1 0 0", result.output
    assert lines.get("REFUSED") == "REFUSED True", result.output


@pytest.mark.slow
def test_the_transport_suite_passes_on_a_real_vcan0() -> None:
    """``tests/bus/can/test_bus_transports.py``'s SocketCAN cases, which skip on a kernel
    without AF_CAN, run in the VM against its ``vcan0``: round trip, ordering (300 frames in a
    burst: the socket's enlarged receive buffer holds them) and a batch pass; the
    lockstep-equality cases skip there, saying why."""
    ok, why = socketcan_vm.vm_status()
    if not ok:
        pytest.skip(why)
    command = (
        f"{shlex.quote(sys.executable)} -m pytest -q -p no:cacheprovider -rs "
        "tests/bus/can/test_bus_transports.py -k socketcan"
    )
    env = {"PYTHONDONTWRITEBYTECODE": "1"}
    result = socketcan_vm.run_in_vm(command, cwd=str(REPO), timeout_s=900, env=env)
    assert result.returncode == 0, result.output
    summary = [ln for ln in result.output.splitlines() if " passed" in ln]
    assert summary and "failed" not in summary[-1], result.output
    assert summary[-1].startswith("3 passed"), result.output  # round trip, ordering, batch
    assert "no simulated send time" in result.output
