"""The firmware's CAN link (firmware/port/linux/can_link.h) through
build/port_probe, against real python-can buses.

udp_multicast tests run only where loopback is the only interface up (inside
scripts/armhil-ns, as `make test` runs them); each uses its own group and
port. The guard tests make a further, nested namespace with a veth pair (this
kernel has no dummy links)."""

from __future__ import annotations

import json
import os
import random
import shutil
import socket
import subprocess
import sys
import time

import can
import pytest

from helpers.link import FLAG_ERROR, FLAG_EXTENDED, FLAG_FD, FLAG_REMOTE, PROBE, LinkProbe


def links_up() -> list[str]:
    """Non-loopback interfaces that are up, in this network namespace (netlink,
    not /sys/class/net, which shows the namespace that mounted sysfs)."""
    out = subprocess.run(["ip", "-j", "link", "show"], capture_output=True, text=True, check=True)
    return [l["ifname"] for l in json.loads(out.stdout)
            if "UP" in l.get("flags", []) and "LOOPBACK" not in l.get("flags", [])]


def has_link(name: str) -> bool:
    return subprocess.run(["ip", "link", "show", name], capture_output=True).returncode == 0


@pytest.fixture
def group_port(port_builds):
    up = links_up()
    if up:
        if has_link("vcan0"):
            pytest.skip(f"not in a private namespace ({', '.join(up)} up): udp_multicast "
                        "is tested where there is no vcan0")
        pytest.fail(f"udp_multicast tests must run inside scripts/armhil-ns "
                    f"(non-loopback up: {', '.join(up)}); use `make test`")
    return f"239.74.{random.randint(0, 255)}.{random.randint(1, 254)}", random.randint(20000, 40000)


@pytest.fixture
def link(group_port):
    group, port = group_port
    probe = LinkProbe(f"udp_multicast:{group}:{port}")
    assert probe.opened == "open ok", probe.opened
    yield probe
    probe.close()


@pytest.fixture
def pybus(group_port):
    group, port = group_port
    bus = can.Bus(interface="udp_multicast", channel=group, port=port, hop_limit=1, fd=True)
    yield bus
    bus.shutdown()


def flags_of(msg: can.Message) -> int:
    return ((FLAG_EXTENDED if msg.is_extended_id else 0) | (FLAG_REMOTE if msg.is_remote_frame else 0)
            | (FLAG_FD if msg.is_fd else 0) | (FLAG_ERROR if msg.is_error_frame else 0))


FRAMES = [
    can.Message(arbitration_id=0x101, is_extended_id=False, data=b""),
    can.Message(arbitration_id=0x7FF, is_extended_id=False, data=b"\x01\x02\x03"),
    can.Message(arbitration_id=0x1FFFFFFF, is_extended_id=True, data=bytes(range(8))),
    can.Message(arbitration_id=0x55, is_extended_id=False, is_remote_frame=True, dlc=6),
    can.Message(arbitration_id=0x123456, is_extended_id=True, is_fd=True, data=bytes(range(64))),
    can.Message(arbitration_id=0x10, is_extended_id=False, is_fd=True, data=bytes(range(12))),
]


def expect(msg: can.Message):
    return (msg.arbitration_id, flags_of(msg), msg.dlc, b"" if msg.is_remote_frame else bytes(msg.data))


def drain(bus: can.BusABC, timeout: float = 0.3) -> list[can.Message]:
    got = []
    while (m := bus.recv(timeout)) is not None:
        got.append(m)
    return got


def test_python_can_to_firmware(link, pybus):
    for msg in FRAMES:
        pybus.send(msg)
    for msg in FRAMES:
        assert link.recv(1_000_000) == expect(msg)
    assert link.recv(200_000) is None


def test_firmware_to_python_can_and_no_own_frames(link, pybus, group_port):
    group, port = group_port
    other = can.Bus(interface="udp_multicast", channel=group, port=port, hop_limit=1, fd=True)
    try:
        for msg in FRAMES:
            data = b"" if msg.is_remote_frame else bytes(msg.data)
            assert link.send(msg.arbitration_id, flags_of(msg), data, msg.dlc) == 0
        for bus in (pybus, other):                 # every python-can bus gets them
            got = [m for m in drain(bus) if m.arbitration_id in {f.arbitration_id for f in FRAMES}]
            assert [expect(m) for m in got] == [expect(m) for m in FRAMES]
            assert all(m.channel is None and not m.bitrate_switch for m in got)
        # ...and the firmware's own frames do not come back to it.
        assert link.recv(300_000) is None
    finally:
        other.shutdown()


def test_two_firmware_links(group_port, link):
    group, port = group_port
    b = LinkProbe(f"udp_multicast:{group}:{port}")
    try:
        assert b.opened == "open ok"
        assert link.send(0x42, 0, b"\xaa") == 0
        assert b.recv(1_000_000) == (0x42, 0, 1, b"\xaa")
        assert b.send(0x43, FLAG_EXTENDED, b"\xbb\xcc") == 0
        assert link.recv(1_000_000) == (0x43, FLAG_EXTENDED, 2, b"\xbb\xcc")
        assert link.recv(100_000) is None and b.recv(100_000) is None
    finally:
        b.close()


def test_other_groups_on_the_same_port_are_not_heard(link, group_port):
    group, port = group_port
    other_group = "239.75.0.1" if group != "239.75.0.1" else "239.75.0.2"
    other = can.Bus(interface="udp_multicast", channel=other_group, port=port, hop_limit=1, fd=False)
    try:
        other.send(can.Message(arbitration_id=0x99, is_extended_id=False, data=b"x"))
        assert link.recv(300_000) is None
    finally:
        other.shutdown()


def test_bad_datagrams_are_ebadmsg_and_the_link_goes_on(link, pybus, group_port):
    group, port = group_port
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
        for junk in (b"", b"\x93\x01\x02\x03", b"\x8b\xa9time", b"\xff" * 5000):
            s.sendto(junk, (group, port))
            assert link.recv(1_000_000) == -74, junk[:8]       # -EBADMSG
    finally:
        s.close()
    pybus.send(can.Message(arbitration_id=0x1, is_extended_id=False, data=b"\x05"))
    assert link.recv(1_000_000) == (0x1, 0, 1, b"\x05")


def kernel_drops(pid: int) -> int:
    """Datagrams the kernel dropped for the UDP sockets of process pid
    (/proc/net/udp's drops column; a socket filter's drops count there)."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        target = os.readlink(f"/proc/{pid}/fd/{fd}")
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    lines = open("/proc/net/udp").read().splitlines()[1:]
    return sum(int(f[-1]) for f in (line.split() for line in lines) if f[9] in inodes)


def test_filter_delivers_only_matching_ids(group_port, pybus):
    """SocketCAN's CAN_RAW_FILTER meaning, with the kernel BPF prefilter and
    recvmmsg: the firmware's node filter (low 4 bits == 1) plus the broadcast
    e-stop (id 0). (The old paths' switch, ARMHIL_OLD_PATHS, is gone: an old
    path is measured by building an old revision.)"""
    group, port = group_port
    probe = LinkProbe(f"udp_multicast:{group}:{port}")
    try:
        assert probe.opened == "open ok"
        assert probe.cmd("filter 1 f 0 7ff") == "filter 0"
        frames = [can.Message(arbitration_id=i, is_extended_id=ext, data=bytes([k]))
                  for k, (i, ext) in enumerate([(0x011, False), (0x012, False), (0x000, False),
                                                (0x010, False), (0x0A1, False), (0x0A2, False),
                                                (0x7F1, False), (0x12345671, True),
                                                (0x12345672, True), (0x001, False)])]
        frames.append(can.Message(arbitration_id=0x21, is_extended_id=False, is_remote_frame=True,
                                  dlc=3))
        frames.append(can.Message(arbitration_id=0x22, is_extended_id=False, is_fd=True,
                                  data=bytes(12)))
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
        for m in frames[:5]:
            pybus.send(m)
        s.sendto(b"\x93junk", (group, port))       # undecodable: still reported, and counted
        for m in frames[5:]:
            pybus.send(m)
        s.close()
        kept = [expect(m) for m in frames if (m.arbitration_id & 0xF) == 1 or m.arbitration_id == 0]
        got = []
        while (r := probe.recv(300_000)) is not None:
            got.append(r)
        assert got == kept[:3] + [-74] + kept[3:]
        # ...and the kernel, not the probe, threw away python-can's frames of
        # other ids (0x012, 0x010, 0x0A2, the FD 0x22): the socket's drop count
        assert kernel_drops(probe.proc.pid) == 4
        assert probe.cmd("filter") == "filter 0"     # no filter: everything again
        pybus.send(frames[1])
        assert probe.recv(1_000_000) == expect(frames[1])
    finally:
        probe.close()


def test_send_many_sends_in_order_and_counts_what_it_cannot(group_port, pybus):
    group, port = group_port
    probe = LinkProbe(f"udp_multicast:{group}:{port}")
    try:
        # the third frame's id does not fit 11 bits: refused, the others still go
        assert probe.cmd("sendmany 21:0:0102 a1:0:03 800:0:04 7ff:1:0506 5:0:-") == "sentmany 1"
        got = [(m.arbitration_id, m.is_extended_id, bytes(m.data)) for m in drain(pybus)]
        assert got == [(0x21, False, b"\x01\x02"), (0xA1, False, b"\x03"), (0x7FF, True, b"\x05\x06"),
                       (0x5, False, b"")]
    finally:
        probe.close()


def test_recv_timeouts(link):
    """A zero timeout polls; a timeout waits at least that long (lower bounds
    only: a busy machine may wait longer, never shorter)."""
    assert link.recv(0) is None
    t1 = time.monotonic()
    assert link.recv(250_000) is None
    assert time.monotonic() - t1 >= 0.25 - 0.002
    assert link.cmd("fd").split()[1] != "-1"


def test_own_frames_do_not_end_a_wait_early(link):
    assert link.send(0x5, 0, b"") == 0
    t0 = time.monotonic()
    assert link.recv(200_000) is None
    assert time.monotonic() - t0 >= 0.19


def test_send_refuses_frames_the_bus_cannot_carry(link):
    assert link.send(0x800, 0, b"") == -22                       # -EINVAL
    assert link.send(0x20000000, FLAG_EXTENDED, b"") == -22
    assert link.send(0x1, 0, bytes(9)) == -22
    assert link.send(0x1, FLAG_REMOTE | FLAG_FD, b"", 0) == -22
    assert link.send(0x1, 0x40, b"") == -22


# ------------------------------------------------------------ open errors

def probe_open(spec: str, *extra: str) -> tuple[int, str]:
    r = subprocess.run([str(PROBE), "link", spec, *extra], input="quit\n",
                       capture_output=True, text=True, timeout=10)
    return r.returncode, r.stdout.strip().splitlines()[0] if r.stdout.strip() else r.stderr


@pytest.mark.parametrize("spec,needle", [
    ("udp_multicast:ff15:7079:7468:6f6e:6465:6d6f:6d63:6173", "only IPv4"),
    ("udp_multicast:[ff15::1]:43113", "only IPv4"),
    ("udp_multicast:10.1.2.3", "not a multicast address"),
    ("udp_multicast:127.0.0.1:43113", "not a multicast address"),
    ("udp_multicast:239.1.2.3:0", "bad port"),
    ("udp_multicast:239.1.2.3:70000", "bad port"),
    ("udp_multicast:239.1.2.3:12ab", "bad port"),
    ("udp_multicast:", "missing or bad group"),
    ("udp_multicast:not.an.ip", "not an IPv4 address"),
    ("socketcan:", "bad interface name"),
    ("socketcan:averyveryverylongname0", "bad interface name"),
    ("vcan0", "unknown CAN link"),
    ("", "unknown CAN link"),
])
def test_bad_specs_fail_with_a_reason(port_builds, spec, needle):
    rc, line = probe_open(spec)
    assert rc == 3 and line.startswith("open error: ") and needle in line, line
    assert "\n" not in line


def test_socketcan_without_the_interface_fails_cleanly(port_builds):
    name = "vcan0" if not has_link("vcan0") else "nosuchcan9"
    rc, line = probe_open(f"socketcan:{name}")
    assert rc == 3, line
    assert line.startswith("open error: socketcan: ")
    assert "Address family not supported" in line or f"no interface {name}" in line, line


@pytest.mark.skipif(not has_link("vcan0"), reason="needs vcan0 (kernel with SocketCAN)")
def test_socketcan_round_trip_on_vcan0(port_builds):
    link = LinkProbe("socketcan:vcan0")
    bus = can.Bus(interface="socketcan", channel="vcan0", fd=True)
    try:
        assert link.opened == "open ok", link.opened
        for msg in FRAMES[:4]:
            bus.send(msg)
            assert link.recv(1_000_000) == expect(msg)
        for msg in FRAMES[:4]:
            data = b"" if msg.is_remote_frame else bytes(msg.data)
            assert link.send(msg.arbitration_id, flags_of(msg), data, msg.dlc) == 0
            got = bus.recv(1.0)
            assert got is not None and expect(got) == expect(msg)
        assert link.recv(200_000) is None                      # no own frames
    finally:
        bus.shutdown()
        link.close()


# ------------------------------------------------------------------ guard

def in_nested_netns(script: str) -> subprocess.CompletedProcess:
    """Runs sh -c script in a fresh network namespace (root: unshare --net;
    otherwise a user namespace too)."""
    unshare = shutil.which("unshare")
    if unshare is None:
        pytest.skip("unshare not available")
    cmd = [unshare, "--net"] if os.getuid() == 0 else [unshare, "--user", "--map-root-user", "--net"]
    r = subprocess.run(cmd + ["sh", "-ec", "ip link set lo up; ip link set lo multicast on; " + script],
                       capture_output=True, text=True, timeout=30)
    if r.returncode == 97:
        pytest.skip(r.stderr.strip())
    return r


def nested_probe(spec: str, extra: str = "") -> str:
    return f'printf "quit\\n" | {PROBE} link {spec} {extra} || true'


def test_guard_refuses_with_a_non_loopback_interface_up(port_builds):
    spec = "udp_multicast:239.74.1.1:43113"
    r = in_nested_netns(
        "ip link add d0 type veth peer name d1 || exit 97; "
        "ip link set d0 up; ip link set d1 up; ip route add 224.0.0.0/4 dev lo; "
        f"echo A; {nested_probe(spec)}; echo B; {nested_probe(spec, '--allow-real-network')}; "
        f"ip link set d0 down; ip link set d1 down; echo C; {nested_probe(spec)}")
    assert r.returncode == 0, r.stderr
    out = r.stdout.split("\n")
    a, b, c = out[out.index("A") + 1], out[out.index("B") + 1], out[out.index("C") + 1]
    assert a == ("open error: refusing udp_multicast: non-loopback interface(s) up (d0, d1); "
                 "run inside the armhil namespace (scripts/armhil-ns run -- ...) "
                 "or pass --allow-real-network"), a
    assert b == "open ok", b
    assert c == "open ok", c          # interfaces that exist but are down do not count


SNIFFER = r"""
import socket, struct, sys, time
ifname, port, secs = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(3))  # ETH_P_ALL
s.bind((ifname, 0))
s.settimeout(0.05)
ours = control = 0
end = time.monotonic() + secs
while time.monotonic() < end:
    try:
        pkt = s.recv(65536)
    except socket.timeout:
        continue
    except OSError as e:  # ENETDOWN once, when the link changes state
        if e.errno != 100:
            raise
        continue
    if len(pkt) < 42 or pkt[12:14] != b"\x08\x00" or pkt[23] != 17:
        continue
    ihl = (pkt[14] & 0x0F) * 4
    dport = struct.unpack(">H", pkt[14 + ihl + 2:14 + ihl + 4])[0]
    payload = pkt[14 + ihl + 8:]
    if dport == port:
        if payload.startswith(b"control"):
            control += 1
        else:
            ours += 1
print(f"sniffed ours={ours} control={control}", flush=True)
"""


def test_frames_stay_on_loopback_if_an_interface_comes_up_later(port_builds, tmp_path):
    """Defence in depth: a link opened while isolated keeps sending on lo even
    when an interface comes up afterwards and takes the multicast route. A
    plain socket sent the same way (the control) does leave through it."""
    sniffer = tmp_path / "sniff.py"
    sniffer.write_text(SNIFFER)
    r = in_nested_netns(
        "ip link add d0 type veth peer name d1 || exit 97; ip route add 224.0.0.0/4 dev lo; "
        f"{sys.executable} {sniffer} d1 43113 2.0 & "
        f"( sleep 0.7; printf 'send 12 0 0102\\nsend 13 0 03\\nquit\\n' ) | "
        f"{PROBE} link udp_multicast:239.74.1.2:43113 & "
        "sleep 0.3; ip link set d1 up; ip link set d0 up; ip route replace 224.0.0.0/4 dev d0; "
        "sleep 0.6; "
        f"{sys.executable} -c \"import socket; s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); "
        "s.sendto(b'control', ('239.74.1.2', 43113))\"; wait")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert [l for l in lines if not l.startswith("sniffed")] == ["open ok", "sent 0", "sent 0"], r.stdout
    assert "sniffed ours=0 control=1" in lines, r.stdout + r.stderr
