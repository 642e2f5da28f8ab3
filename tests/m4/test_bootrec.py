"""The boot records (firmware/port/m4/bootrec.c), host build through
ctypes, against the Linux armfw's --print-boot-records: the records of any
option set rebuild the same configuration, field for field, whatever their
order; a bad record is refused; the CRC-32 is zlib's over armfw's output."""

from __future__ import annotations

import ctypes
import random
import subprocess
import zlib

import pytest

from helpers import built

pytestmark = pytest.mark.unit

OK, DEFERRED, SYNTAX, UNKNOWN, BAD_INDEX, OUT_OF_RANGE = range(6)

OPTION_SETS = [
    [],
    ["--lockstep"],
    ["--lockstep", "--node", "3", "--rate", "500", "--kp", "123.456,200,7.25", "--kd", "3,2,1",
     "--i-clamp", "50", "--payload", "2.5", "--no-gravity-comp", "--feedforward",
     "--masses", "0.4,0.6,0.7", "--floor", "-0.25", "--effort", "100,150,2000"],
    ["--effort", "1000,1000,1000", "--i-clamp", "900,900,900"],      # above the default effort limit
    ["--joint-min=-3.1,-1.5,-2", "--joint-max", "3.1,1.5,2", "--links", "0.5,1.25,0.75"],
]


def armfw_records(options) -> str:
    r = subprocess.run([str(built("armfw")), "--print-boot-records", *options],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return r.stdout


class Boot:
    def __init__(self, lib) -> None:
        self.lib = lib
        self.b = ctypes.create_string_buffer(lib.fw_m4test_sizeof_bootrec())
        lib.fw_bootrec_begin(self.b)

    def take(self, line: str) -> int:
        raw = line.encode()
        return self.lib.fw_bootrec_take(self.b, raw, len(raw))

    def finish(self) -> list[tuple[str, int, str]]:
        size = self.lib.fw_m4test_sizeof_problem()
        out = ctypes.create_string_buffer(size * 16)
        n = self.lib.fw_bootrec_finish(self.b, out, 16)
        probs = []
        ptr = ctypes.sizeof(ctypes.c_void_p)
        for k in range(min(n, 16)):     # fw_cfg_problem_t: field, joint (int8), reason
            at = ctypes.addressof(out) + k * size
            field = ctypes.string_at(ctypes.c_void_p.from_address(at).value).decode()
            joint = ctypes.c_int8.from_address(at + ptr).value
            reason = ctypes.string_at(ctypes.c_void_p.from_address(at + 2 * ptr).value).decode()
            probs.append((field, joint, reason))
        return probs

    def records(self) -> str:
        cfg = self.lib.fw_m4test_bootrec_cfg(self.b)
        buf = ctypes.create_string_buffer(64)
        lines = []
        for k in range(self.lib.fw_bootrec_count()):
            n = self.lib.fw_bootrec_render(cfg, k, buf)
            lines.append(buf.raw[:n].decode() + "\n")
        return "".join(lines)

    def crc(self) -> int:
        return self.lib.fw_bootrec_crc32(self.lib.fw_m4test_bootrec_cfg(self.b))


@pytest.mark.parametrize("options", OPTION_SETS, ids=lambda o: " ".join(o) or "defaults")
def test_records_rebuild_armfws_configuration(m4_host, options):
    want = armfw_records(options)
    assert len(want.splitlines()) == m4_host.fw_bootrec_count()
    for order in ("as printed", "reversed", "shuffled"):
        lines = want.splitlines()
        if order == "reversed":
            lines.reverse()
        elif order == "shuffled":
            random.Random(len(want)).shuffle(lines)
        b = Boot(m4_host)
        for line in lines:
            assert b.take(line) in (OK, DEFERRED), line
        assert b.finish() == [], order
        assert b.records() == want, order
        assert b.crc() == zlib.crc32(want.encode())


def test_the_defaults_are_armfws_defaults(m4_host):
    """No record at all: fw_ctrl_cfg_default(), what armfw starts from."""
    b = Boot(m4_host)
    assert b.finish() == []
    assert b.records() == armfw_records([])


@pytest.mark.parametrize("line, result", [
    ("F rate_hz 0 5000000000", OUT_OF_RANGE),        # 5 Hz: below the row's 10 Hz
    ("F links 3 1000000000", BAD_INDEX),
    ("F no_such 0 1", UNKNOWN),
    ("P no_such 0 1", UNKNOWN),
    ("P p 3 65536", BAD_INDEX),
    ("P gravity_comp 1 65536", BAD_INDEX),           # not per joint: joint 0 only
    ("P p 0 -1", OUT_OF_RANGE),
    ("P p 0 4294967296", OUT_OF_RANGE),
    ("F rate_hz 0 1e9", SYNTAX),
    ("F rate_hz 0  1000", SYNTAX),
    ("F rate_hz 0 99999999999999999999", SYNTAX),    # beyond int64
    ("X rate_hz 0 1", SYNTAX),
    ("F rate_hz 0", SYNTAX),
    ("", SYNTAX),
])
def test_bad_records_are_refused(m4_host, line, result):
    b = Boot(m4_host)
    before = b.records()
    assert b.take(line) == result
    assert m4_host.fw_m4test_bootrec_refused(b.b) == 1
    assert b.records() == before


def test_a_parameter_out_of_range_is_retried_then_reported(m4_host):
    b = Boot(m4_host)
    assert b.take("P i_clamp 0 655360000") == DEFERRED        # 10000 N*m > the effort limit
    assert b.finish() == [("i_clamp", 0, "refused by its row")]


def test_the_core_check_is_reported(m4_host):
    """Each record within its row, the rule between them broken."""
    b = Boot(m4_host)
    assert b.take("F status_hz 0 1000000000000") == OK        # 1000 Hz
    assert b.take("F rate_hz 0 500000000000") == OK           # 500 Hz < status_hz
    assert ("status_hz", -1, "above rate_hz") in b.finish()
