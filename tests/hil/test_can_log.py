"""CAN captures (hil.can_log) read back by python-can's own readers and decoded by cantools."""

from __future__ import annotations

from pathlib import Path

import can
import cantools
import pytest

from bus.can import codec
from bus.errors import ConfigError
from bus.messages import Command, Mode, Status
from hil.can_log import FORMATS, CanCapture, capture_path

DB = cantools.database.load_file(str(codec.DBC_PATH))


def _frames() -> tuple[list, list]:
    cmd = codec.encode_command(Command(3, Mode.POSITION, 5, 0.25, 0.0))
    (st,) = codec.encode_status(
        Status(3, 9, 2, Mode.POSITION, 0, 0.3, 0.29, 1.5, 2.5, 0.7, 11.0, 0), fd=True
    )
    return [cmd], [st]


@pytest.mark.parametrize("fmt", FORMATS)
def test_a_capture_reads_back_frame_for_frame_and_decodes_with_the_dbc(
    tmp_path: Path, fmt: str
) -> None:
    rx, tx = _frames()
    path = capture_path(tmp_path, "left_leg", fmt)  # type: ignore[arg-type]
    cap = CanCapture(path, "left_leg")
    for k in range(3):
        cap.record(k * 1_000_000, rx, tx)
    cap.close()
    assert cap.frames == 6
    got = list(can.LogReader(str(path)))
    assert [m.arbitration_id for m in got] == [rx[0].arbitration_id, tx[0].arbitration_id] * 3
    assert [bytes(m.data) for m in got] == [rx[0].data, tx[0].data] * 3
    assert [m.timestamp for m in got] == pytest.approx([0, 0, 1e-3, 1e-3, 2e-3, 2e-3], abs=1e-6)
    assert [m.is_fd for m in got] == [rx[0].is_fd, tx[0].is_fd] * 3
    status = DB.decode_message(got[1].arbitration_id, bytes(got[1].data))
    assert status["Torque"] == pytest.approx(2.5, abs=1e-3)
    assert status["LinkPosition"] == pytest.approx(0.29, abs=1e-4)
    if fmt == "asc":  # the ASCII format keeps the direction
        assert [m.is_rx for m in got] == [True, False] * 3


def test_bad_capture_settings_are_config_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="format must be one of"):
        capture_path(tmp_path, "b", "pcap")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="clock must be"):
        CanCapture(tmp_path / "b.log", "b", clock="gps")  # type: ignore[arg-type]
