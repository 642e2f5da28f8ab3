"""udp_multicast frames never leave the private namespace.

Two throw-away namespaces joined by a veth pair: A, where the stack would run
with a non-loopback interface up, and B, an observer listening for the
group on its end of the wire. The firmware and the Python bus helper must
refuse to start in A, and B must hear nothing. A positive control sends with
the guard overridden, proving that B would have heard a leak.
"""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
import textwrap

import pytest

from helpers import ROOT

pytestmark = pytest.mark.stack

# Every UDP datagram that reaches B's end of the wire, whatever its group or
# port (a raw packet socket sees them all), until the test says stop.
OBSERVER = textwrap.dedent("""
    import json, signal, socket, struct, sys
    s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(0x0003))   # ETH_P_ALL
    s.bind(("vb", 0))
    s.settimeout(0.1)
    seen, stop = {}, []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    print("ready", flush=True)
    while not stop:
        try:
            pkt = s.recv(65535)
        except socket.timeout:
            continue
        except InterruptedError:
            continue
        eth = struct.unpack("!H", pkt[12:14])[0]
        if eth == 0x0800 and pkt[23] == 17:                       # IPv4, UDP
            ihl = (pkt[14] & 0x0F) * 4
            dst = socket.inet_ntoa(pkt[30:34])
            port = struct.unpack("!H", pkt[14 + ihl + 2:14 + ihl + 4])[0]
        elif eth == 0x86DD and pkt[20] == 17:                     # IPv6, UDP
            dst = socket.inet_ntop(socket.AF_INET6, pkt[38:54])
            port = struct.unpack("!H", pkt[56:58])[0]
        else:
            continue                                             # ARP, MLD, ND: the link's own
        key = f"{dst}:{port}"
        seen[key] = seen.get(key, 0) + 1
    print(json.dumps(seen), flush=True)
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


class Observer:
    """B's raw view of its end of the wire; stop() -> {"dst:port": datagrams}."""

    def __init__(self, ns_b):
        self.p = subprocess.Popen(["ip", "netns", "exec", ns_b, sys.executable, "-c", OBSERVER],
                                  stdout=subprocess.PIPE, text=True)
        assert self.p.stdout.readline().strip() == "ready"

    def stop(self) -> dict:
        self.p.terminate()
        out, _ = self.p.communicate(timeout=30)
        return json.loads(out.strip().splitlines()[-1])


def bus_defaults():
    """The group and port every armhil sender uses unless told otherwise."""
    from armproto import config

    b = config.bus()
    return b["udp_group"], int(b["udp_port"])


def run_in(ns, *cmd, timeout=60, drop_env=(), **extra_env):
    env = {k: v for k, v in os.environ.items() if k not in ("ARMHIL_CHANNEL", *drop_env)}
    env.update(ARMHIL_INTERFACE="udp_multicast", **extra_env)
    return subprocess.run(["ip", "netns", "exec", ns, *cmd], capture_output=True, text=True,
                          timeout=timeout, env=env)


def test_guard_refuses_and_nothing_leaves(veth_pair, tmp_path):
    """Every sender of the stack, on the stack's own group and port, started
    where a real interface is up: each refuses in one line, and B hears no
    UDP datagram at all (any group, any port) until all of them have exited."""
    a, b = veth_pair
    group, port = bus_defaults()
    obs = Observer(b)
    fw = run_in(a, str(ROOT / "build" / "armfw"), "--can", f"udp_multicast:{group}:{port}", "--lockstep")
    py = run_in(a, sys.executable, "-c", "from armproto.bus import open_bus; "
                "open_bus().send(__import__('can').Message())")
    plant = run_in(a, sys.executable, "-m", "sim_bridge", "--lockstep", "--duration", "0.1")
    armctl = str(ROOT / ".venv" / "bin" / "armctl")
    ctl = run_in(a, armctl, "goal", "1", "1", "1")      # told it is in a namespace: the guard
    ctl_plain = run_in(a, armctl, "goal", "1", "1", "1", drop_env=("ARMHIL_NETNS", "ARMHIL_RUN"),
                       ARMHIL_RUN_ROOT=str(tmp_path))   # a user's shell: no stack to join
    seen = obs.stop()                                   # every sender has exited
    assert fw.returncode != 0 and "refusing udp_multicast" in fw.stderr and "va" in fw.stderr
    assert py.returncode != 0 and "refusing udp_multicast" in py.stderr
    assert plant.returncode == 2 and "refusing udp_multicast" in plant.stderr
    assert ctl.returncode == 2 and "refusing udp_multicast" in ctl.stderr
    # from a plain shell armctl sees a real interface and no armhil stack to
    # join: one line, exit 1, and it never opens the bus
    assert ctl_plain.returncode == 1 and "no armhil stack is running" in ctl_plain.stderr
    assert seen == {}, f"datagrams left the namespace: {seen}"


def test_positive_control_a_leak_would_be_seen(veth_pair):
    """The same observer, the same group and port: with the guard overridden
    the datagrams do reach B, so the empty result above means something."""
    a, b = veth_pair
    group, port = bus_defaults()
    obs = Observer(b)
    send = ("import can\n"
            "from armproto.bus import open_bus\n"
            "bus = open_bus('udp_multicast', allow_real_network=True)\n"
            "for _ in range(20):\n"
            "    bus.send(can.Message(arbitration_id=0x11, data=b'x', is_extended_id=False))\n"
            "bus.shutdown()\n")
    r = run_in(a, sys.executable, "-c", send)
    seen = obs.stop()
    assert r.returncode == 0, r.stderr
    assert seen.get(f"{group}:{port}", 0) >= 10, seen
