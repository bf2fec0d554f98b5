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

# one CAN FD frame (12 bytes, BRS) from one socketcan bus to another over vcan0
EXCHANGE = """
import can
tx = can.Bus(interface="socketcan", channel="vcan0", fd=True)
rx = can.Bus(interface="socketcan", channel="vcan0", fd=True)
payload = bytes(range(1, 13))
tx.send(can.Message(arbitration_id=0x123, data=payload, is_fd=True, bitrate_switch=True,
                    is_extended_id=False))
m = rx.recv(5)
assert m is not None, "no frame within 5 s"
print("GOT", hex(m.arbitration_id), m.is_fd, m.bitrate_switch, m.dlc, m.data.hex(), m.channel)
tx.shutdown()
rx.shutdown()
"""


@pytest.mark.slow
def test_python_can_fd_frame_crosses_vcan0_in_a_real_kernel() -> None:
    ok, why = socketcan_vm.vm_status()
    if not ok:
        pytest.skip(why)
    command = f"{shlex.quote(sys.executable)} -c {shlex.quote(EXCHANGE)}"
    result = socketcan_vm.run_in_vm(command, cwd=str(REPO), timeout_s=600)
    assert result.returncode == 0, result.output
    got = [line for line in result.output.splitlines() if line.startswith("GOT ")]
    assert got == ["GOT 0x123 True True 12 0102030405060708090a0b0c vcan0"], result.output
