"""make soak-long's line of progress (bench/soak_long.progress_line): what a
user watching a two-hour run reads every minute. The run itself is
tests/bench/test_soak_long_soak.py."""

from __future__ import annotations

import sys

import pytest

from helpers import ROOT

pytestmark = pytest.mark.unit

sys.path.insert(0, str(ROOT / "bench"))
try:
    from soak_long import progress_line
finally:
    sys.path.remove(str(ROOT / "bench"))

OUTCOME = {"sent": 953, "reached": 900, "rejected": 50, "aborted": 2, "unanswered": 1, "cut_short": 0}


def test_the_line_says_how_far_how_fast_and_how_long_to_go():
    line = progress_line(9000, 8 * 3600, 1800, OUTCOME, 54_000, 0)
    # 2.5 of 8 simulated hours at 5x: 5.5 h left take 1.1 h = 1 h 06 min
    assert line == ("soak-long: 2.50 of 8 simulated hours (RTF 5.00), 952 goals answered, "
                    "1 unanswered, host 52.7 MB, socket drops 0; about 1 h 06 min to go")


def test_before_the_first_sample_nothing_is_made_up():
    line = progress_line(0, 8 * 3600, 0, dict.fromkeys(OUTCOME, 0), None, None)
    assert "host ?" in line and "socket drops ?" in line and "about ? to go" in line
    assert "RTF 0.00" in line
