"""The feed-forward end to end: switched over CAN (PARAM FEEDFORWARD, read
back), acting in the firmware on its own quintic move, with 30 kg: the
tracking error of a 0.5 rad move of each joint collapses and the settling
tail after the move disappears; a set-point step is left alone."""

from __future__ import annotations

import pytest

from armtune import runner, trial

pytestmark = pytest.mark.stack


def test_feedforward_switched_over_can_tracks_the_move():
    moves = lambda ff: [trial.joint_move(j, 0.5, feedforward=ff, window_s=1.5) for j in range(3)] + [  # noqa: E731
        trial.step_move(2, feedforward=ff, window_s=1.0)]
    off, on = runner.run_trials([trial.make_spec("seed-30kg", moves(ff), payload_kg=30.0,
                                                 label=f"ff {ff}") for ff in (False, True)], workers=2)
    assert off["status"] == on["status"] == "ok", (off["reason"], on["reason"])
    for m_off, m_on in zip(off["moves"][:3], on["moves"][:3]):
        assert m_off["tracking_mrad"] > 10.0                  # Table 8 lags its move by far
        assert m_on["tracking_mrad"] < 0.5                    # the inverse dynamics carry it
        assert m_on["tail_s"] == 0.0                          # settled when the set point arrives
        assert m_off["tail_s"] is None or m_off["tail_s"] > 0.1
    # a step has no trajectory: the same response with and without
    s_off, s_on = off["moves"][3], on["moves"][3]
    assert {k: s_off[k] for k in ("rise_s", "overshoot_pct", "settling_s", "sse_mrad")} == \
           {k: s_on[k] for k in ("rise_s", "overshoot_pct", "settling_s", "sse_mrad")}
