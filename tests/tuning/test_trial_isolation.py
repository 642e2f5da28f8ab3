"""Trials in parallel do not see each other's frames: each pool worker has a
private network namespace, each trial its own multicast group and port. The
negative control puts two trials on one bus and shows the count that the
positive test checks does see a stranger's frames."""

from __future__ import annotations

import threading

from armtune import runner, trial


def specs():
    # different node ids, so a frame of the other trial is recognisable
    return [trial.make_spec("seed-unloaded", [trial.step_move(j, window_s=1.0) for j in range(3)],
                            node=node, label=f"node {node}") for node in (1, 2)]


def test_parallel_trials_hear_only_themselves():
    results = runner.run_trials(specs(), workers=2)
    for r in results:
        assert r["status"] == "ok", r["reason"]
        assert r["frames_foreign"] == 0
        assert r["run"]["frames_ours"] > 3000       # it did hear its own stack


def test_negative_control_two_trials_on_one_bus_do_see_each_other():
    """In this test's own namespace (make test runs in one), two trials
    forced onto the same group and port."""
    out = [None, None]

    def go(k, spec):
        out[k] = trial.run_trial(spec, bus_address=("239.77.250.250", 47001), allow_shared_namespace=True)

    threads = [threading.Thread(target=go, args=(k, s)) for k, s in enumerate(specs())]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(r is not None for r in out)
    assert all(r["frames_foreign"] > 100 for r in out), [r["frames_foreign"] for r in out]
