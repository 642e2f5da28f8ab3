"""The plant's faults (sim_bridge.faults) through the bridge, against a fake
firmware on the isolated udp_multicast bus: lost encoder frames cost resends
and never a wrong step, a frozen encoder, a stalled joint, a restart, a
stopped encoder in real time (counted in the plant's ticks)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from armproto.ticks import TickClock
from helpers.plant_fakes import NODE, FakeFirmware, stepped_directly
from sim_bridge.faults import FaultSpec
from sim_bridge.loop import run_bridge
from sim_bridge.plant import Plant

pytestmark = pytest.mark.stack


def test_lockstep_with_dropped_encoder_frames_is_still_exact(robot_cfg, bus_factory):
    """Lost encoder frames cost resends, never a wrong or repeated step."""
    fw_bus, plant_bus = bus_factory(), bus_factory()
    n = 200
    with Plant(robot_cfg) as plant, FakeFirmware(fw_bus):
        stats = run_bridge(plant_bus, plant, node=NODE, lockstep=True, duration_s=n * 1e-3,
                           resend_timeout_s=0.01, faults=FaultSpec(drop=0.1, seed=5))
        q = plant.joint_positions()
    f = stats.extra["faults"]
    assert stats.ticks == n and f["dropped"] > 10
    # every dropped encoder frame was resent (EE frames may be dropped too: not resent)
    assert stats.resends >= f["dropped"] - n // 10 - 5
    np.testing.assert_array_equal(q, stepped_directly(robot_cfg, n))


def test_freeze_encoder_and_stall(robot_cfg, bus_factory):
    def zero(fw, tick, n):
        return [(tick, [0.0, 0.0, 0.0], 0, NODE)]

    fw_bus, plant_bus = bus_factory(), bus_factory()
    spec = FaultSpec(freeze_encoder=[(0.05, 0.10)], stall=[(1, 0.15, 0.25)])
    seen = []
    with Plant(robot_cfg, home=[0.0, 0.0, 0.0]) as plant, FakeFirmware(fw_bus, zero) as fw:
        stats = run_bridge(plant_bus, plant, node=NODE, lockstep=True, duration_s=0.3, faults=spec,
                           on_tick=lambda pl, st: seen.append(pl.joint_positions()[1]))
    q1_wire = [q[1] for _, q in fw.encoders]
    # encoder frame i carries the state after i ticks: frozen for ticks 50..99
    frozen = q1_wire[50:100]
    assert len(set(frozen)) == 1 and q1_wire[100] < frozen[0] - 1e-3
    assert q1_wire[49] != q1_wire[101]
    # the physics did not freeze meanwhile
    assert seen[99] < seen[49] - 1e-3
    # joint 1 blocked for ticks 150..249 (steps 151..250), falling before and after
    assert abs(seen[249] - seen[150]) < 1e-4
    assert seen[149] < seen[100] - 1e-3 and seen[-1] < seen[250] - 1e-4
    assert stats.extra["faults"]["frozen_frames"] == 50
    assert stats.extra["faults"]["stall_ticks"] == 100


def test_restart_goes_silent_and_comes_back_at_home(robot_cfg, bus_factory):
    fw_bus, plant_bus = bus_factory(), bus_factory()
    home = robot_cfg["home"]["q_rad"]
    with Plant(robot_cfg) as plant, FakeFirmware(fw_bus) as fw:
        t0 = time.monotonic()
        stats = run_bridge(plant_bus, plant, node=NODE, lockstep=True, duration_s=0.2,
                           faults=FaultSpec(restart=[(0.1, 0.2)]))
        wall = time.monotonic() - t0
    assert stats.ticks == 200 and stats.extra["faults"]["restarts"] == 1
    assert wall >= 0.2
    ticks = [t for t, _ in fw.encoders]
    assert ticks[:101] == list(range(101))
    # after the restart: tick 0 again, at home, then counting on
    assert ticks[101] == 0 and ticks[102:105] == [1, 2, 3]
    np.testing.assert_allclose(fw.encoders[101][1], home, atol=2 ** -16)
    assert not np.allclose(fw.encoders[100][1], home, atol=1e-3)


def test_stop_encoder_in_real_time(robot_cfg, bus_factory):
    fw_bus, plant_bus = bus_factory(), bus_factory()
    with Plant(robot_cfg) as plant, FakeFirmware(fw_bus) as fw:
        stats = run_bridge(plant_bus, plant, node=NODE, lockstep=False, duration_s=0.3,
                           faults=FaultSpec(stop_encoder=[(0.1, 0.15)]))
    assert stats.extra["faults"]["stopped_frames"] == 50
    # counted in the plant's ticks, not the clock: one hole of exactly the 50
    # ticks of the window, every other tick's frame there
    clock, steps = TickClock(), []
    for tick, _ in fw.encoders:
        steps.append(clock.on_encoder(tick))
    holes = [(a, b) for a, b in zip(steps, steps[1:]) if b - a != 1]
    assert holes == [(99, 150)], holes        # the frames of ticks 100..149 (0.10..0.15 s)
    with pytest.raises(ValueError, match="real-time"):
        run_bridge(plant_bus, plant, lockstep=True, faults=FaultSpec(stop_encoder=[(0.1, 0.15)]))
