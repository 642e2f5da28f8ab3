"""A rig run is deterministic: the same calls give byte-identical CAN logs
and truth, plainly, under two CPU-bound processes, and in a pool worker."""

from __future__ import annotations

import hashlib
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import pytest

pytestmark = pytest.mark.stack


def run_once(out: str) -> dict:
    """A scenario with everything that could vary: a goal, a parameter, an
    e-stop, a clear and a second goal (run in any process)."""
    from armrig import Rig

    with Rig() as rig:
        rig.enable()
        g = rig.goal(1.2, 0.5, 1.4)
        rig.run(seconds=0.2)
        rig.set_param("d", 900.0, joint=1)
        rig.wait_goal(g)
        rig.estop()
        rig.run(ticks=50)
        rig.clear()
        rig.enable()
        rig.wait_goal(rig.goal(0.8, -0.6, 1.9))
        rig.run(ticks=100)
        rig.run_data.save(out)
        frames = len(rig.run_data)
    return {"frames": frames, **{f: hashlib.sha256((Path(out) / f).read_bytes()).hexdigest()
                                 for f in ("can.log", "truth.csv")}}


def test_three_runs_are_byte_identical(tmp_path):
    plain = run_once(str(tmp_path / "plain"))
    loops = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        loaded = run_once(str(tmp_path / "loaded"))
    finally:
        for p in loops:
            p.kill()
            p.wait()
    with ProcessPoolExecutor(1, mp_context=get_context("spawn")) as pool:
        pooled = pool.submit(run_once, str(tmp_path / "pool")).result()
    assert plain["frames"] > 3000
    assert plain == loaded == pooled
    assert (tmp_path / "plain" / "can.log").read_bytes() == (tmp_path / "pool" / "can.log").read_bytes()


def test_the_log_reads_back_in_python_can_and_cantools(tmp_path):
    import can
    import cantools

    from armproto.dbc import dbc_path
    from armrig import Recording

    run_once(str(tmp_path / "r"))
    msgs = list(can.LogReader(str(tmp_path / "r" / "can.log")))
    db = cantools.database.load_file(dbc_path())
    names = {db.get_message_by_frame_id(m.arbitration_id & ~0xF).name for m in msgs}
    assert {"ENCODER_FEEDBACK", "TORQUE_SETPOINT", "CART_GOAL", "ESTOP", "COMMAND_ACK"} <= names
    back = Recording.load(tmp_path / "r")
    assert back.frames() == Recording.load(tmp_path / "r").frames()
    assert len(back.truth) > 1000
