"""Every format python-can writes for us round-trips armhil's frames through
armhil.canlog (CanLog, read_log): ids, data and the spacing of the
timestamps (no bus)."""

from __future__ import annotations

import can
import numpy as np
import pytest

from armproto.dbc import encode

pytestmark = pytest.mark.unit


def frame_key(m: can.Message):
    return (m.arbitration_id, m.is_extended_id, bytes(m.data))


FORMATS = [".blf", ".asc", ".log", ".csv", ".trc", ".mf4"]


@pytest.mark.parametrize("suffix", FORMATS)
def test_every_format_round_trips_armhil_frames(suffix, tmp_path):
    from armhil.canlog import CanLog, read_log

    sent = [encode("ENCODER_FEEDBACK", 1, ENC_TICK=k % 128, ENC_Q0=0.001 * k, ENC_Q1=-0.5,
                   ENC_Q2=1.25) for k in range(300)]
    sent += [encode("COMMAND", 3, CMD_CODE=1, CMD_SEQ=7), encode("ESTOP", 0, ESTOP_REQUEST=1)]
    for k, m in enumerate(sent):
        m.timestamp = 1000.0 + k * 0.001
    log = CanLog(tmp_path / f"x{suffix}")
    for m in sent:
        log.on_message_received(m)
    log.stop()
    back = list(read_log(tmp_path / f"x{suffix}"))
    assert [frame_key(m) for m in back] == [frame_key(m) for m in sent]
    # Some formats keep times relative to the first frame: the spacing is what replay uses.
    rel = lambda ms: np.asarray([m.timestamp for m in ms]) - ms[0].timestamp  # noqa: E731
    np.testing.assert_allclose(rel(back), rel(sent), rtol=0, atol=2e-6)


def test_a_process_starts_without_asammdf_and_still_writes_and_reads_mf4(tmp_path):
    """armproto imports python-can as if asammdf were absent (0.6 s of every
    process's start); naming a .mf4 log loads it (armproto.enable_mf4)."""
    import subprocess
    import sys

    code = ("import sys, armctl.main, can, armhil.canlog as c\n"
            "assert 'asammdf' not in sys.modules and 'pandas' not in sys.modules, 'loaded at start-up'\n"
            "from armproto.dbc import encode\n"
            f"w = c.CanLog({str(tmp_path / 'x.mf4')!r})\n"
            "w.on_message_received(encode('COMMAND', 3, CMD_CODE=1, CMD_SEQ=7)); w.stop()\n"
            f"print(len(list(c.read_log({str(tmp_path / 'x.mf4')!r}))))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["1"]
