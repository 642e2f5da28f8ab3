"""armhil.busload: CRC-15, bit stuffing, the worst-case bound, the computed
load, and the measured load from a scripted bus (no bus of its own).

Pass criteria are in the asserts; those that matter most:
- the default configuration's computed worst case is <= 40 % of 1 Mbit/s;
- the DBC's cycle times are the ones configs/rates.toml makes the stack use.
The load measured on a running stack: test_busload_measured.py; the CLI:
tests/cli/test_busload_cli.py.
"""

from __future__ import annotations

import itertools
import random

import can
import pytest

from armproto import ArmhilError, config
from armhil.busload import (computed_load, config_cycle_times, crc15, cycle_time_mismatches,
                            exact_worst_case_bits, format_table, frame_bit_sequence, frame_bits,
                            max_stuff_bits, measure, message_bits, stuff_bit_count,
                            worst_case_bits)
from armproto.dbc import db

pytestmark = pytest.mark.unit

RNG = random.Random(20240505)


def bits_of(text: str) -> list[int]:
    return [int(c) for c in text if c in "01"]


# ---- independent oracles (written differently from the product on purpose) ----

def crc15_by_division(bits) -> int:
    """Remainder of bits(x) * x^15 divided by the generator, on a Python int."""
    gen = 0xC599                                  # x^15 + 0x4599: the full generator
    value = int("".join(map(str, bits)) or "0", 2) << 15
    for shift in range(value.bit_length() - 16, -1, -1):
        if value >> (shift + 15) & 1:
            value ^= gen << shift
    return value


def stuffed_string(bits) -> str:
    """The bits as sent, inserted stuff bits in brackets: a transmitter by the book."""
    out, history = [], []
    for b in bits:
        out.append(str(b))
        history.append(b)
        if len(history) >= 5 and len(set(history[-5:])) == 1:
            out.append(f"[{1 - b}]")
            history.append(1 - b)
    return "".join(out)


def destuff(sent: list[int]) -> list[int]:
    """A receiver by the book: after five equal bits, drop the next one (which must differ)."""
    out, run, last, i = [], 0, None, 0
    while i < len(sent):
        b = sent[i]
        out.append(b)
        run = run + 1 if b == last else 1
        last = b
        i += 1
        if run == 5 and i < len(sent):
            assert sent[i] != b, "stuff bit missing"
            last, run = sent[i], 1
            i += 1
    return out


# ---- CRC-15 ----------------------------------------------------------------------

def test_crc15_check_value():
    # CRC-15/CAN in the CRC RevEng catalogue: width 15, poly 0x4599, init 0,
    # no reflection, check ("123456789") = 0x059e.
    bits = [int(b) for c in b"123456789" for b in format(c, "08b")]
    assert crc15(bits) == 0x059E


def test_crc15_matches_polynomial_division():
    for _ in range(300):
        bits = [RNG.getrandbits(1) for _ in range(RNG.randint(1, 120))]
        assert crc15(bits) == crc15_by_division(bits)


# ---- bit stuffing ----------------------------------------------------------------

@pytest.mark.parametrize("pattern,stuff", [
    ("0000", 0),
    ("00000", 1),
    ("000001111", 2),          # the stuff bit 1 and 1111 make the next run of five
    ("0000011110000", 3),
    ("00000111110000", 2),     # five ones after the stuff bit's own 1: 1[1]1111 is one run
    ("0101010101", 0),
    ("1111100000", 2),
])
def test_stuff_count_hand_patterns(pattern, stuff):
    assert stuff_bit_count(bits_of(pattern)) == stuff
    assert stuffed_string(bits_of(pattern)).count("[") == stuff


def test_stuff_count_agrees_with_a_transmitter_and_receiver_by_the_book():
    for _ in range(500):
        bits = [RNG.getrandbits(1) for _ in range(RNG.randint(1, 140))]
        sent = bits_of(stuffed_string(bits))
        assert "000000" not in "".join(map(str, sent)) and "111111" not in "".join(map(str, sent))
        assert destuff(sent) == bits
        assert stuff_bit_count(bits) == len(sent) - len(bits)


@pytest.mark.parametrize("length", range(1, 15))
def test_the_bound_is_the_exhaustive_maximum(length):
    """floor((L-1)/4), the stuffing term of the Davis et al. formula, is the
    most stuff bits any L-bit sequence needs: checked over all 2^L sequences."""
    worst = max(stuff_bit_count(bits) for bits in itertools.product((0, 1), repeat=length))
    assert worst == max_stuff_bits(length)


@pytest.mark.parametrize("length", [5, 34, 42, 98, 118])
def test_the_worst_pattern_reaches_the_bound(length):
    # five equal bits, then runs of four alternating: each run plus the stuff
    # bit before it makes five.
    pattern = ([0] * 5 + [1, 1, 1, 1, 0, 0, 0, 0] * 20)[:length]
    assert stuff_bit_count(pattern) == max_stuff_bits(length)


# ---- whole frames, checked by hand -----------------------------------------------

HAND_FRAMES = [
    # (id, data, sent bits SOF..CRC with [stuff bits], CRC, total length on the wire)
    # ESTOP of node 1: SOF 0 | id 000 0000 0001 | RTR 0 IDE 0 r0 0 | DLC 0001 | 0000 0001 | CRC
    (0x001, b"\x01", "00000[1]00000[1]0100000[1]0100000[1]001011100110110101", 0x39B5, 42 + 4 + 13),
    # ENCODER_FEEDBACK of node 1 with an all-zero payload: a stuff bit every five
    # data bits (the most a constant payload can cost), 14 in all, yet below the
    # bound's 24: the bound needs runs of four, which fixed bits (IDE, r0) break.
    (0x011, bytes(8), "00000[1]0010001000100000[1]" + "00000[1]" * 12 + "00110101101101001",
     0x6B69, 98 + 14 + 13),
    # all ones after the header: a stuff bit every five bits inside the run of ones
    (0x021, b"\xff" * 8, "00000[1]0100001000100011111[0]" + "11111[0]" * 12 + "0101000100000[1]1",
     0x5441, 98 + 15 + 13),
    # alternating payload: only the run of seven ones in the CRC (0x657F) is stuffed
    (0x123, b"\x55" * 8, "0" "00100100011" "000" "1000" + "01" * 32 + "11001010" "11111[0]11",
     0x657F, 98 + 1 + 13),
    # id 0x7FF, no data
    (0x7FF, b"", "011111[0]11111[0]100000[1]00010011100101111", 0x272F, 34 + 3 + 13),
]


@pytest.mark.parametrize("fid,data,sent,crc,total", HAND_FRAMES,
                         ids=[f"{f[0]:03x}-{f[1].hex() or 'empty'}" for f in HAND_FRAMES])
def test_hand_checked_frames(fid, data, sent, crc, total):
    seq = frame_bit_sequence(fid, data)
    assert crc15(seq[:-15]) == crc == crc15_by_division(seq[:-15])
    assert stuffed_string(seq) == sent
    assert frame_bits(fid, data) == total
    assert total <= worst_case_bits(len(data))


def test_frame_layout_standard_and_extended():
    std = frame_bit_sequence(0x123, b"\xAA\xBB")
    assert len(std) == 34 + 16
    assert std[0] == 0 and std[1:12] == bits_of(format(0x123, "011b"))
    assert std[12:15] == [0, 0, 0]                     # RTR, IDE, r0
    assert std[15:19] == bits_of("0010")
    ext_id = 0x18FF50E5
    ext = frame_bit_sequence(ext_id, b"\x01\x02\x03", extended=True)
    assert len(ext) == 54 + 24
    assert ext[1:12] == bits_of(format(ext_id >> 18, "011b"))
    assert ext[12:14] == [1, 1]                        # SRR, IDE recessive
    assert ext[14:32] == bits_of(format(ext_id & 0x3FFFF, "018b"))
    assert ext[32:35] == [0, 0, 0]                     # RTR, r1, r0
    rtr = frame_bit_sequence(0x123, remote=True, dlc=8)
    assert len(rtr) == 34 and rtr[12] == 1 and rtr[15:19] == [1, 0, 0, 0]


def test_message_bits_of_python_can_frames():
    m = can.Message(arbitration_id=0x001, data=b"\x01", is_extended_id=False)
    assert message_bits(m) == 59
    m = can.Message(arbitration_id=0x18FF50E5, data=bytes(8), is_extended_id=True)
    assert 54 + 64 + 13 <= message_bits(m) <= worst_case_bits(8, extended=True)
    with pytest.raises(ValueError):
        message_bits(can.Message(arbitration_id=1, data=bytes(12), is_fd=True))


# ---- the worst case ----------------------------------------------------------------

@pytest.mark.parametrize("n,std,ext", [(0, 55, 80), (1, 65, 90), (2, 75, 100), (3, 85, 110),
                                       (8, 135, 160)])
def test_worst_case_formula(n, std, ext):
    # by hand: 47 + 8n + floor((34 + 8n - 1)/4) and 67 + 8n + floor((54 + 8n - 1)/4)
    assert worst_case_bits(n) == std == 47 + 8 * n + (34 + 8 * n - 1) // 4
    assert worst_case_bits(n, extended=True) == ext == 67 + 8 * n + (54 + 8 * n - 1) // 4


@pytest.mark.parametrize("fid,n", [(0x001, 0), (0x001, 1), (0x7FF, 1), (0x051, 2), (0x0B1, 2)])
def test_exact_worst_case_is_the_exhaustive_maximum(fid, n):
    payloads = (bytes(p) for p in itertools.product(range(256), repeat=n))
    assert exact_worst_case_bits(fid, n) == max(frame_bits(fid, p) for p in payloads)


@pytest.mark.parametrize("msg", db().messages, ids=lambda m: m.name)
def test_exact_worst_case_lies_between_real_frames_and_the_bound(msg):
    fid = msg.frame_id | 1
    exact = exact_worst_case_bits(fid, msg.length)
    assert exact <= worst_case_bits(msg.length)
    seen = max(frame_bits(fid, RNG.randbytes(msg.length)) for _ in range(2000))
    assert seen <= exact
    assert frame_bits(fid, bytes(msg.length)) <= exact


# ---- computed load -----------------------------------------------------------------

def test_default_configuration_computed_load():
    load = computed_load()
    by_name = {r.name: r for r in load.rows}
    assert set(by_name) == {"ENCODER_FEEDBACK", "TORQUE_SETPOINT", "SETPOINT_TRACE",
                            "FW_STATUS", "FW_COUNTERS", "PLANT_EE", "PLANT_STATUS"}
    assert {r.name for r in load.events} == {m.name for m in db().messages} - set(by_name)
    assert all(r.kbit_s == 0 for r in load.events)
    # by hand: (1000 + 1000 + 500 + 10 + 10 + 100 + 10) frames/s x 135 bits = 355 050 bit/s
    assert by_name["ENCODER_FEEDBACK"].kbit_s == pytest.approx(135.0)
    assert by_name["SETPOINT_TRACE"].percent == pytest.approx(6.75)
    assert load.frames_per_s == pytest.approx(2630.0)
    assert load.bits_per_s == pytest.approx(355_050.0)
    assert load.percent == pytest.approx(35.505)
    assert load.percent <= 40.0, "the default configuration must stay <= 40 % of 1 Mbit/s"


def test_computed_load_scales_with_nodes_and_bitrate():
    base = computed_load().percent
    assert computed_load(nodes=2).percent == pytest.approx(2 * base)
    assert computed_load(bitrate=500_000).percent == pytest.approx(2 * base)
    assert computed_load(nodes=3, bitrate=125_000).bits_per_s == pytest.approx(3 * 355_050.0)
    with pytest.raises(ArmhilError):
        computed_load(nodes=17)
    with pytest.raises(ArmhilError):
        computed_load(bitrate=0)


def test_exact_total_is_below_the_bound():
    load = computed_load(node=1, exact=True)
    assert all(r.bits_exact is not None and r.bits_exact <= r.bits for r in load.rows)
    assert 0.9 * load.percent < load.exact_percent <= load.percent
    assert "bits exact" in format_table(load)


def test_dbc_cycle_times_agree_with_configs():
    rates = config.rates()
    want = config_cycle_times(rates)
    have = {name: db().get_message_by_name(name).cycle_time for name in want}
    assert cycle_time_mismatches(rates) == [], (
        f"dbc/arm.dbc GenMsgCycleTime {have} != configs/rates.toml {want}")
    # and the mismatch check does see a change
    assert cycle_time_mismatches(dict(rates, trace_divider=rates["trace_divider"] + 1))


# ---- measured load, from a scripted bus --------------------------------------------

class ScriptedBus:
    """Frames with given receive timestamps; the clock advances as they are read."""

    def __init__(self, clock, frames):
        self.clock, self.frames = clock, list(frames)

    def recv(self, timeout=None):
        if not self.frames:
            self.clock.t += timeout or 0.0
            return None
        msg = self.frames.pop(0)
        self.clock.t = max(self.clock.t, msg.timestamp)
        return msg


class Clock:
    def __init__(self, t):
        self.t = t

    def __call__(self):
        return self.t


def test_measure_counts_exact_lengths_inside_the_window():
    t0 = 1_000_000.0
    clock = Clock(t0)
    enc = [can.Message(timestamp=t0 + 0.001 * k, arbitration_id=0x011, data=RNG.randbytes(8),
                       is_extended_id=False) for k in range(1000)]
    stale = can.Message(timestamp=t0 - 5.0, arbitration_id=0x011, data=bytes(8), is_extended_id=False)
    other = [can.Message(timestamp=t0 + 0.1 * k, arbitration_id=0x012, data=bytes(8),
                         is_extended_id=False) for k in range(10)]
    unknown = can.Message(timestamp=t0 + 0.5, arbitration_id=0x7F0, data=b"", is_extended_id=False)
    late = can.Message(timestamp=t0 + 1.5, arbitration_id=0x011, data=bytes(8), is_extended_id=False)
    frames = sorted(enc + other + [unknown], key=lambda m: m.timestamp)
    bus = ScriptedBus(clock, [stale] + frames + [late])
    load = measure(bus, 1.0, clock=clock)
    rows = {r.frame_id: r for r in load.rows}
    assert rows[0x011].frames == 1000 and rows[0x011].rate_hz == pytest.approx(1000.0)
    assert rows[0x011].name == "ENCODER_FEEDBACK" and rows[0x011].sender == "PLANT"
    assert rows[0x012].frames == 10 and rows[0x012].bits == frame_bits(0x012, bytes(8)) == 125
    assert rows[0x7F0].name == "?"
    total = sum(frame_bits(m.arbitration_id, bytes(m.data)) for m in frames)
    assert load.bits_per_s == pytest.approx(total)
    assert rows[0x011].bits_max <= worst_case_bits(8)

    bus = ScriptedBus(Clock(t0), [stale] + frames + [late])
    only2 = measure(bus, 1.0, node=2, clock=bus.clock)
    assert [r.frame_id for r in only2.rows] == [0x012]
