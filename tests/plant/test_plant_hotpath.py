"""The plant's fast path behaves as the library path it replaces: Plant.step's
torque clamp (plain floats) applies exactly what numpy's clip would (the
oracle, computed here), for ordinary, saturating and non-finite torques,
braked or stalled (no bus). Its ports on a bus: test_plant_ports.py."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from sim_bridge.plant import Plant

pytestmark = pytest.mark.unit


def torque_sequence(n, seed=5):
    rng = random.Random(seed)
    specials = [math.nan, math.inf, -math.inf, 5000.0, -5000.0, -0.0, 1e308, 3000.5, -3000.25,
                2999.99]
    out = []
    for k in range(n):
        tau = [rng.uniform(-120, 120) for _ in range(3)]
        if k % 7 == 0:
            tau[rng.randrange(3)] = rng.choice(specials)
        out.append(tau)
    return out


def run_plant(robot_cfg, as_array=False):
    qs, applied = [], []
    with Plant(robot_cfg) as pl:
        for k, tau in enumerate(torque_sequence(600)):
            if k == 200:
                pl.set_stalled({1})
            if k == 300:
                pl.set_stalled(())
            pl.step(np.array(tau) if as_array else tau, brake=400 <= k < 450)
            qs.append(pl.joint_positions())
            applied.append(pl.applied_torques.copy())
        assert pl.joint_angles() == tuple(pl.joint_positions())
        effort = np.asarray(pl.params.effort_nm, dtype=float)
    return np.array(qs), np.array(applied), effort


def test_the_clamp_applies_what_numpy_clip_gives(robot_cfg):
    q, applied, effort = run_plant(robot_cfg)
    q_arr, a_arr, _ = run_plant(robot_cfg, as_array=True)
    assert np.all(np.isfinite(q))
    for k, tau in enumerate(torque_sequence(600)):
        t = np.asarray(tau, dtype=float)
        want = np.zeros(3) if 400 <= k < 450 else np.clip(np.where(np.isfinite(t), t, 0.0),
                                                            -effort, effort)
        np.testing.assert_array_equal(applied[k], want, err_msg=f"tick {k}")
    np.testing.assert_array_equal(q_arr, q)
    np.testing.assert_array_equal(a_arr, applied)


def test_step_refuses_a_wrong_number_of_torques(robot_cfg):
    with Plant(robot_cfg) as pl, pytest.raises(ValueError):
        pl.step([1.0, 2.0])
