"""udp_multicast frames never leave the private namespace.

Two throw-away namespaces joined by a veth pair: A, where the stack would run
with a non-loopback interface up, and B, an observer listening for the
group on its end of the wire. The firmware and the Python bus helper must
refuse to start in A, and B must hear nothing. A positive control sends with
the guard overridden, proving that B would have heard a leak.
"""

from __future__ import annotations

import os
import random
import subprocess
import sys
import textwrap
import time

import pytest

from armhil import ROOT

OBSERVER = textwrap.dedent("""
    import socket, struct, sys, time
    group, port, secs = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    s.bind(("", port))
    s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP,
                 socket.inet_aton(group) + socket.inet_aton("169.254.77.2"))
    s.settimeout(0.1)
    print("ready", flush=True)
    n, end = 0, time.monotonic() + secs
    while time.monotonic() < end:
        try:
            s.recv(4096); n += 1
        except socket.timeout:
            pass
    print(n, flush=True)
""")


def sh(*args, check=True):
    return subprocess.run(list(args), capture_output=True, text=True, check=check, timeout=60)


@pytest.fixture
def veth_pair():
    if os.geteuid() != 0:
        pytest.fail("the isolation test needs root (ip netns); run it through `make test` as root")
    tag = f"{os.getpid() % 10000}{random.randint(0, 99)}"
    a, b = f"armhilA{tag}", f"armhilB{tag}"
    sh("ip", "netns", "add", a)
    sh("ip", "netns", "add", b)
    try:
        sh("ip", "link", "add", "va", "netns", a, "type", "veth", "peer", "name", "vb", "netns", b)
        # link-local addresses on a wire between two namespaces of our own
        for ns, dev, addr in ((a, "va", "169.254.77.1/24"), (b, "vb", "169.254.77.2/24")):
            sh("ip", "-n", ns, "link", "set", "lo", "up")
            sh("ip", "-n", ns, "addr", "add", addr, "dev", dev)
            sh("ip", "-n", ns, "link", "set", dev, "up")
            sh("ip", "-n", ns, "route", "add", "224.0.0.0/4", "dev", dev)
        yield a, b
    finally:
        sh("ip", "netns", "del", a, check=False)
        sh("ip", "netns", "del", b, check=False)


def observe(ns_b, group, port, secs):
    p = subprocess.Popen(["ip", "netns", "exec", ns_b, sys.executable, "-c", OBSERVER,
                          group, str(port), str(secs)], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    return p


def test_guard_refuses_and_nothing_leaves(veth_pair):
    a, b = veth_pair
    group, port = "239.74.200.9", 43999
    obs = observe(b, group, port, 6.0)
    # the firmware refuses udp_multicast while va is up
    fw = subprocess.run(["ip", "netns", "exec", a, str(ROOT / "build" / "armfw"),
                         "--can", f"udp_multicast:{group}:{port}", "--lockstep"],
                        capture_output=True, text=True, timeout=30)
    assert fw.returncode != 0
    assert "refusing udp_multicast" in fw.stderr and "va" in fw.stderr
    # so does the Python bus helper (armctl and the plant use it)
    py = subprocess.run(["ip", "netns", "exec", a, sys.executable, "-c",
                         "from armproto.bus import open_bus; "
                         f"open_bus('udp_multicast', '{group}').send(__import__('can').Message())"],
                        capture_output=True, text=True, timeout=60)
    assert py.returncode != 0 and "refusing udp_multicast" in py.stderr
    ctl = subprocess.run(["ip", "netns", "exec", a, str(ROOT / ".venv" / "bin" / "armctl"),
                          "goal", "1", "1", "1", "-i", "udp_multicast", "-c", group],
                         capture_output=True, text=True, timeout=60)
    assert ctl.returncode == 2 and "refusing udp_multicast" in ctl.stderr
    assert obs.communicate(timeout=30)[0].strip() == "0"


def test_positive_control_a_leak_would_be_seen(veth_pair):
    a, b = veth_pair
    group, port = "239.74.200.10", 43998
    obs = observe(b, group, port, 4.0)
    time.sleep(0.2)
    send = ("import can, time\n"
            "from armproto.bus import open_bus\n"
            f"bus = open_bus('udp_multicast', '{group}', allow_real_network=True, port={port})\n"
            "for _ in range(20):\n"
            "    bus.send(can.Message(arbitration_id=0x11, data=b'x', is_extended_id=False)); time.sleep(0.05)\n")
    r = subprocess.run(["ip", "netns", "exec", a, sys.executable, "-c", send],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert int(obs.communicate(timeout=30)[0].strip()) >= 10
