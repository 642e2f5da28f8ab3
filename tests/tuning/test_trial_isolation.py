"""Trials in parallel do not see each other's frames: each pool worker has a
private network namespace, each trial's rig a multicast group and port of its
own. A trial's frames_foreign is its rig's count of another node's frames;
that the count does see a stranger on a shared bus (the negative control) is
tests/rig/test_isolation.py's, where two rigs are put on one bus."""

from __future__ import annotations

import pytest

from armtune import runner, trial

pytestmark = pytest.mark.stack


def test_parallel_trials_hear_only_themselves():
    # different node ids, so a frame of the other trial is recognisable
    specs = [trial.make_spec("seed-unloaded", [trial.step_move(j, window_s=1.0) for j in range(3)],
                             node=node, label=f"node {node}") for node in (1, 2)]
    results = runner.run_trials(specs, workers=2)
    for r in results:
        assert r["status"] == "ok", r["reason"]
        assert r["frames_foreign"] == 0
        assert r["run"]["frames_ours"] > 3000       # it did hear its own stack
