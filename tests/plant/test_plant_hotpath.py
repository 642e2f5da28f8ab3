"""The plant's fast paths behave as the library paths they replace:

- Plant.step without numpy moves the arm exactly as with numpy's clip
  (same floats into PyBullet, bit for bit), for ordinary, saturating and
  non-finite torques, braked or stalled;
- the bridge on its own udp_multicast socket (sim_bridge.bridge._UdpPort)
  and on python-can's bus.send/recv (_BusPort, ARMHIL_OLD_PATHS=plant_socket)
  run the same lockstep to the same joint angles, and the socket path
  counts a datagram python-can could not read instead of dying on it.
"""

from __future__ import annotations

import math
import random
import socket
import time

import numpy as np
import pytest

import sim_bridge.bridge as bridge
import sim_bridge.plant as plant_mod
from plant_fakes import NODE, FakeFirmware
from sim_bridge.bridge import run_bridge
from sim_bridge.plant import Plant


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


def run_plant(robot_cfg, numpy_step: bool, monkeypatch, as_array=False):
    monkeypatch.setattr(plant_mod, "_NUMPY_STEP", numpy_step)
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
    return np.array(qs), np.array(applied)


def test_step_without_numpy_is_bit_for_bit_the_numpy_step(robot_cfg, monkeypatch):
    q_np, a_np = run_plant(robot_cfg, True, monkeypatch)
    q_py, a_py = run_plant(robot_cfg, False, monkeypatch)
    q_arr, a_arr = run_plant(robot_cfg, False, monkeypatch, as_array=True)
    assert np.all(np.isfinite(q_np))
    np.testing.assert_array_equal(q_py, q_np)
    np.testing.assert_array_equal(a_py, a_np)
    np.testing.assert_array_equal(q_arr, q_np)
    np.testing.assert_array_equal(a_arr, a_np)


def test_step_refuses_a_wrong_number_of_torques(robot_cfg):
    with Plant(robot_cfg) as pl, pytest.raises(ValueError):
        pl.step([1.0, 2.0])


def lockstep_run(robot_cfg, bus_factory, n, garbage=0):
    """n lockstep ticks against the fake firmware; `garbage` undecodable
    datagrams are queued on the bus first (both sides receive them)."""
    fw_bus, plant_bus = bus_factory(), bus_factory()
    with Plant(robot_cfg) as plant, FakeFirmware(fw_bus) as fw:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
        for _ in range(garbage):
            s.sendto(b"\x93junk", (bus_factory.channel, bus_factory.port))
        s.close()
        stats = run_bridge(plant_bus, plant, node=NODE, lockstep=True, duration_s=n * 1e-3)
        time.sleep(0.05)
        return stats, plant.joint_positions(), fw


@pytest.mark.parametrize("old", ["", "plant_socket"], ids=["own socket", "python-can bus"])
def test_both_ports_run_the_same_lockstep(robot_cfg, bus_factory, monkeypatch, old):
    if bus_factory.interface != "udp_multicast":
        pytest.skip("the own-socket path is udp_multicast's")
    monkeypatch.setenv("ARMHIL_OLD_PATHS", old)
    stats, q, fw = lockstep_run(robot_cfg, bus_factory, 300)
    assert stats.ticks == 300 and stats.stale_torque == 0 and stats.undecodable == 0
    with Plant(robot_cfg) as ref:
        for _ in range(300):
            ref.step(list(bridge_tau()))
        np.testing.assert_array_equal(q, ref.joint_positions())
    assert [t for t, _ in fw.encoders[:130]] == [k % 128 for k in range(130)]


def bridge_tau():
    from plant_fakes import TAU
    return TAU


def test_the_own_socket_counts_undecodable_datagrams_and_goes_on(robot_cfg, bus_factory,
                                                                 monkeypatch):
    if bus_factory.interface != "udp_multicast":
        pytest.skip("udp_multicast only")
    monkeypatch.delenv("ARMHIL_OLD_PATHS", raising=False)
    stats, _, fw = lockstep_run(robot_cfg, bus_factory, 400, garbage=20)
    assert fw.undecodable == 20          # it was on the bus...
    assert stats.ticks == 400
    assert stats.undecodable == 20       # ...and the kernel filter lets garbage through: counted
