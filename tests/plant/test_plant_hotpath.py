"""The plant's fast paths behave as the library paths they replace:

- Plant.step's torque clamp (plain floats) applies exactly what numpy's
  clip would (the oracle, computed here), for ordinary, saturating and
  non-finite torques, braked or stalled;
- the loop on its own udp_multicast socket (sim_bridge.ports.UdpPort) and on
  python-can's bus.send/recv (BusPort) run the same lockstep to the same joint
  angles, and the socket path counts a datagram python-can could not read
  instead of dying on it.
"""

from __future__ import annotations

import math
import random
import socket
import time

import numpy as np
import pytest

from helpers.plant_fakes import NODE, FakeFirmware
from sim_bridge.loop import run_bridge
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


class _NotUdp:
    """The bus, not recognisable as python-can's udp_multicast: the loop takes
    python-can's bus.send/bus.recv (sim_bridge.ports.BusPort)."""

    def __init__(self, bus):
        self.bus = bus

    def send(self, msg, timeout=None):
        self.bus.send(msg, timeout)

    def recv(self, timeout=None):
        return self.bus.recv(timeout)


def lockstep_run(robot_cfg, bus_factory, n, garbage=0, own_socket=True):
    """n lockstep ticks against the fake firmware; `garbage` undecodable
    datagrams are queued on the bus first (both sides receive them)."""
    fw_bus, plant_bus = bus_factory(), bus_factory()
    if not own_socket:
        from armproto import dbc
        plant_bus.set_filters([{"can_id": dbc.frame_id("TORQUE_SETPOINT", NODE), "can_mask": 0x7FF}])
        plant_bus = _NotUdp(plant_bus)
    with Plant(robot_cfg) as plant, FakeFirmware(fw_bus) as fw:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
        for _ in range(garbage):
            s.sendto(b"\x93junk", (bus_factory.channel, bus_factory.port))
        s.close()
        stats = run_bridge(plant_bus, plant, node=NODE, lockstep=True, duration_s=n * 1e-3)
        time.sleep(0.05)
        return stats, plant.joint_positions(), fw


@pytest.mark.parametrize("own_socket", [True, False], ids=["own socket", "python-can bus"])
def test_both_ports_run_the_same_lockstep(robot_cfg, bus_factory, own_socket):
    if bus_factory.interface != "udp_multicast":
        pytest.skip("the own-socket path is udp_multicast's")
    stats, q, fw = lockstep_run(robot_cfg, bus_factory, 300, own_socket=own_socket)
    assert stats.ticks == 300 and stats.stale_torque == 0 and stats.undecodable == 0
    with Plant(robot_cfg) as ref:
        for _ in range(300):
            ref.step(list(bridge_tau()))
        np.testing.assert_array_equal(q, ref.joint_positions())
    assert [t for t, _ in fw.encoders[:130]] == [k % 128 for k in range(130)]


def bridge_tau():
    from helpers.plant_fakes import TAU
    return TAU


def test_the_own_socket_counts_undecodable_datagrams_and_goes_on(robot_cfg, bus_factory):
    if bus_factory.interface != "udp_multicast":
        pytest.skip("udp_multicast only")
    stats, _, fw = lockstep_run(robot_cfg, bus_factory, 400, garbage=20)
    assert fw.undecodable == 20          # it was on the bus...
    assert stats.ticks == 400
    assert stats.undecodable == 20       # ...and the kernel filter lets garbage through: counted
