"""The plant's CAN loop on a real udp_multicast bus (inside scripts/armhil-ns).

A thread with its own bus plays the firmware: it answers ENCODER_FEEDBACK
frames with TORQUE_SETPOINT frames and records everything it hears.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from helpers.plant_fakes import NODE, TAU, FakeFirmware, stepped_directly
from helpers.plant_model import fk
from sim_bridge.loop import run_bridge
from sim_bridge.plant import Plant

pytestmark = pytest.mark.stack


def test_lockstep_one_tick_per_answer_wraps_and_sends_ee(robot_cfg, bus_factory):
    fw_bus, plant_bus = bus_factory(), bus_factory()
    n = 300
    with Plant(robot_cfg) as plant, FakeFirmware(fw_bus) as fw:
        stats = run_bridge(plant_bus, plant, node=NODE, lockstep=True, duration_s=n * 1e-3, ee_divider=10)
        q_end = plant.joint_positions()
        assert plant.ticks == n and stats.ticks == n and stats.torque_applied == n
    assert stats.stale_torque == 0 and stats.resends == 0
    # Encoder ticks 0, 1, ..., 127, 0, 1, ...: one frame per step, plus the start.
    ticks = [t for t, _ in fw.encoders]
    assert ticks == [i % 128 for i in range(n + 1)]
    # Deterministic: the CAN run equals the same torques stepped directly.
    np.testing.assert_array_equal(q_end, stepped_directly(robot_cfg, n))
    # The last encoder frame carries the final state, Q16-quantised.
    np.testing.assert_allclose(fw.encoders[-1][1], q_end, atol=2 ** -16)
    # PLANT_EE every 10 ticks, seq wrapping at 16, the tip of the encoder's pose.
    assert stats.ee_sent == n // 10 and len(fw.ees) == n // 10
    assert [seq for _, seq, _ in fw.ees] == [i % 16 for i in range(n // 10)]
    assert [idx for idx, _, _ in fw.ees] == [10 * (i + 1) for i in range(n // 10)]
    for idx, _, xyz in fw.ees:
        q = fw.encoders[idx][1]
        np.testing.assert_allclose(xyz, fk(q), atol=1e-5 + 3 * 2 ** -16 * 2)


def test_lockstep_ignores_wrong_tick_and_other_node(robot_cfg, bus_factory):
    big = [900.0, -900.0, 900.0]

    def policy(fw, tick, n):
        return [((tick + 5) % 128, big, 0, NODE),     # stale / future tick: ignored, counted
                (tick, big, 0, 2),                      # right tick, other node: not ours
                (tick, TAU, 0, NODE)]                   # the answer

    fw_bus, plant_bus = bus_factory(), bus_factory()
    n = 200
    with Plant(robot_cfg) as plant, FakeFirmware(fw_bus, policy) as fw:
        stats = run_bridge(plant_bus, plant, node=NODE, lockstep=True, duration_s=n * 1e-3)
        q_end = plant.joint_positions()
    assert stats.ticks == n
    assert stats.stale_torque == n            # one wrong-tick frame before each answer
    assert stats.torque_rx == 2 * n           # node 2's frames never reach the decoder
    np.testing.assert_array_equal(q_end, stepped_directly(robot_cfg, n))
    assert fw.sent >= 3 * n


def test_lockstep_resends_after_timeout_and_ignores_late_duplicate(robot_cfg, bus_factory):
    dropped = {}

    def policy(fw, tick, n):
        # Tick 7: no answer to the first frame (lost), answer the resend.
        # Tick 9: answer late twice (the original and the resend), as a firmware
        # that was only slow: the second answer is stale and must not step.
        if tick == 7 and n == 1 and "7" not in dropped:
            dropped["7"] = True
            return []
        if tick == 9 and "9" not in dropped:
            if n == 1:
                return []
            dropped["9"] = True
            return [(9, TAU, 0, NODE), (9, TAU, 0, NODE)]
        return [(tick, TAU, 0, NODE)]

    fw_bus, plant_bus = bus_factory(), bus_factory()
    n = 50
    with Plant(robot_cfg) as plant, FakeFirmware(fw_bus, policy) as fw:
        stats = run_bridge(plant_bus, plant, node=NODE, lockstep=True, duration_s=n * 1e-3,
                           resend_timeout_s=0.1)
        q_end = plant.joint_positions()
    # Behaviour, whatever the machine's speed: both lost ticks were sent again
    # (a machine stalled beyond the resend timeout may add resends of its own,
    # never remove one), the late duplicate did not step, and the physics is
    # exactly that of 50 clean ticks.
    assert stats.ticks == n
    assert stats.resends >= 2
    assert stats.stale_torque >= 1
    ticks = [t for t, _ in fw.encoders]
    assert ticks.count(7) >= 2 and ticks.count(9) >= 2
    assert sorted(set(ticks)) == list(range(n + 1)) and ticks == sorted(ticks)
    np.testing.assert_array_equal(q_end, stepped_directly(robot_cfg, n))


def test_lockstep_waits_for_a_late_firmware(robot_cfg, bus_factory):
    fw_bus, plant_bus = bus_factory(), bus_factory()
    with Plant(robot_cfg) as plant, FakeFirmware(fw_bus, start_delay_s=0.35) as fw:
        stats = run_bridge(plant_bus, plant, node=NODE, lockstep=True, duration_s=0.05,
                           startup_resend_s=0.05)
    assert stats.ticks == 50
    assert stats.resends == 0                  # start-up repeats are not resends
    assert stats.encoder_sent >= 50 + 1 + 4    # tick 0 repeated while nobody answered
    assert np.allclose(fw.encoders[0][1], robot_cfg["home"]["q_rad"], atol=2 ** -16)


def test_lockstep_brake_frames_hold(robot_cfg, bus_factory):
    def policy(fw, tick, n):
        return [(tick, [500.0, 500.0, 500.0], 1, NODE)]

    fw_bus, plant_bus = bus_factory(), bus_factory()
    with Plant(robot_cfg, home=[0.0, 0.0, 0.0]) as plant, FakeFirmware(fw_bus, policy):
        stats = run_bridge(plant_bus, plant, node=NODE, lockstep=True, duration_s=0.2)
        assert np.abs(plant.joint_positions()).max() < 1e-4
    assert stats.brake_ticks == 200


def test_realtime_rate_hold_and_torque_timeout(robot_cfg, bus_factory):
    """1 kHz against the wall clock; torque held; > 50 ms silence -> zero torque."""
    def policy(fw, tick, n):
        # Answer only the first 100 encoder frames (0.1 s), then fall silent.
        return [(tick, TAU, 0, NODE)] if len(fw.encoders) <= 100 else []

    applied = []
    fw_bus, plant_bus = bus_factory(), bus_factory()
    with Plant(robot_cfg) as plant, FakeFirmware(fw_bus, policy):
        t0 = time.monotonic()
        stats = run_bridge(plant_bus, plant, node=NODE, lockstep=False, duration_s=0.4,
                           on_tick=lambda pl, st: applied.append((pl.braked, pl.applied_torques.copy())))
        wall = time.monotonic() - t0
    # Behaviour only (a busy machine slips ticks, it never makes them faster):
    # the plant keeps to the clock from below, holds the last torque until
    # the command stream has been silent for the timeout, then applies zero.
    assert stats.ticks == 400
    assert wall >= 0.4 - 0.002, f"real time: 0.4 s simulated in {wall:.3f} s"
    assert stats.torque_timeouts == 1
    first = next(i for i, (braked, _) in enumerate(applied) if not braked)
    torqued = [i for i, (_, tau) in enumerate(applied) if np.allclose(tau, TAU, atol=1e-9)]
    assert torqued and torqued[0] == first and torqued == list(range(first, torqued[-1] + 1))
    last_tau = torqued[-1]
    # the last answer is to encoder frame 100 (sent after tick 100); the torque
    # is held at most the 50 ms timeout after it, i.e. at most 50 ticks plus
    # the tick the answer arrived in (ticks never outrun the wall clock)
    assert 100 <= last_tau <= 100 + 50 + 2, last_tau
    assert all(np.all(tau == 0) for _, tau in applied[last_tau + 1:])
    assert len(applied) - last_tau > 200     # and zero for the rest of the run
