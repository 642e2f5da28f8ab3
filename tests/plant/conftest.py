"""Fixtures of the plant tests: configs, a Plant, isolated udp_multicast buses."""

from __future__ import annotations

import pytest

from armproto import ArmhilError, config
from armproto import bus as armbus
from helpers.bus import fresh_group
from helpers.plant_fakes import netns_isolated


@pytest.fixture(scope="session")
def robot_cfg():
    return config.robot()


@pytest.fixture
def plant(robot_cfg):
    from sim_bridge.plant import Plant

    pl = Plant(robot_cfg)
    yield pl
    pl.close()


@pytest.fixture
def bus_factory(bus_channel):
    """open(): a bus on this test's own group *and port*, closed at teardown.

    Linux delivers multicast to every socket bound to the port whose host
    joined the group (IP_MULTICAST_ALL), so a fresh port per test is what
    really keeps parallel or back-to-back tests apart.
    """
    interface, channel = bus_channel
    port = fresh_group()[1]
    opened = []

    def open_():
        kwargs = {"port": port} if interface == "udp_multicast" else {}
        try:
            b = armbus.open_bus(interface, channel, **kwargs)
        except ArmhilError:
            # armproto.bus checks /sys/class/net, which inside `unshare --net` can
            # still list the host's interfaces; accept only after our own check.
            if interface != "udp_multicast" or not netns_isolated():
                raise
            b = armbus.open_bus(interface, channel, allow_real_network=True, **kwargs)
        opened.append(b)
        return b

    open_.interface, open_.channel, open_.port = interface, channel, port
    yield open_
    for b in opened:
        b.shutdown()
