"""The CAN link's open errors (firmware/port/linux/can_link.h): a spec the
link cannot open fails with one line that says why, before any socket is
bound (build/port_probe; no bus needed)."""

from __future__ import annotations

import pytest

from helpers.link import probe_open

pytestmark = pytest.mark.unit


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
