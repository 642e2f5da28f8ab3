"""The M4 port's SLCAN codec (firmware/port/m4/slcan.c), host build through
ctypes, against python-can's own slcan interface on the same lines: what
python-can writes the codec reads, what the codec writes python-can reads,
and every malformed line is rejected without touching the next one."""

from __future__ import annotations

import ctypes
import random

import can
import pytest

pytestmark = pytest.mark.unit

FLAG_EXTENDED, FLAG_REMOTE, FLAG_FD, FLAG_ERROR = 0x01, 0x02, 0x04, 0x08
L_FRAME, L_REPLY, L_REFUSED, L_PORT, L_BAD = range(5)
MORE, LINE, TOO_LONG = range(3)
LINE_MAX = 1 + 8 + 1 + 128


class Frame(ctypes.Structure):
    _fields_ = [("id", ctypes.c_uint32), ("len", ctypes.c_uint8), ("flags", ctypes.c_uint8),
                ("data", ctypes.c_uint8 * 64)]


class Codec:
    def __init__(self, lib, open_: bool = True) -> None:
        assert ctypes.sizeof(Frame) == lib.fw_m4test_sizeof_frame()
        self.lib = lib
        self.reader = ctypes.create_string_buffer(lib.fw_m4test_sizeof_reader())
        self.state = ctypes.create_string_buffer(lib.fw_m4test_sizeof_state())
        lib.fw_slcan_reader_init(self.reader)
        lib.fw_slcan_state_init(self.state)
        lib.fw_m4test_state_set(self.state, int(open_), 1)

    def feed(self, data: bytes) -> list:
        """Every event of the bytes: ("line", text) or ("too_long",)."""
        out = []
        line, n = ctypes.c_void_p(), ctypes.c_size_t()
        for b in data:
            r = self.lib.fw_slcan_feed(self.reader, b, ctypes.byref(line), ctypes.byref(n))
            if r == LINE:
                out.append(("line", ctypes.string_at(line, n.value)))
            elif r == TOO_LONG:
                out.append(("too_long",))
        return out

    def line(self, text: bytes):
        f = Frame()
        reply = ctypes.create_string_buffer(8)
        n = ctypes.c_size_t()
        kind = self.lib.fw_slcan_line(self.state, text, len(text), ctypes.byref(f), reply,
                                      ctypes.byref(n))
        return kind, f, reply.raw[:n.value]

    def decode(self, text: bytes) -> Frame | None:
        f = Frame()
        return f if self.lib.fw_slcan_decode_frame(text, len(text), ctypes.byref(f)) else None

    def encode(self, fid: int, data: bytes, flags: int = 0) -> bytes:
        f = Frame(fid, len(data), flags)
        f.data[:len(data)] = list(data)
        out = ctypes.create_string_buffer(1 + 8 + 1 + 16 + 1)
        n = self.lib.fw_slcan_encode(ctypes.byref(f), out)
        return out.raw[:n]


@pytest.fixture
def codec(m4_host):
    return Codec(m4_host)


@pytest.fixture
def pycan_loop():
    """python-can's slcan bus on pyserial's loop:// (what it writes comes
    back as what it reads)."""
    bus = can.Bus(interface="slcan", channel="loop://", sleep_after_open=0)
    bus.serialPortOrig.reset_input_buffer()      # its own O
    bus.serialPortOrig.timeout = 1.0              # every line here is complete
    yield bus
    bus.shutdown()


def _random_message(rng: random.Random) -> can.Message:
    kind = rng.choice(["std", "ext", "rtr", "ertr", "fd", "efd", "brs"])
    ext = kind in ("ext", "ertr", "efd")
    fid = rng.randrange(1 << 29) if ext else rng.randrange(1 << 11)
    if kind in ("fd", "efd", "brs"):
        n = rng.choice([0, 1, 5, 8, 12, 16, 20, 24, 32, 48, 64])
        return can.Message(arbitration_id=fid, is_extended_id=ext, is_fd=True,
                           bitrate_switch=kind == "brs", data=rng.randbytes(n))
    if kind in ("rtr", "ertr"):
        return can.Message(arbitration_id=fid, is_extended_id=ext, is_remote_frame=True,
                           dlc=rng.randrange(9))
    return can.Message(arbitration_id=fid, is_extended_id=ext, data=rng.randbytes(rng.randrange(9)))


def test_reads_what_python_can_writes(codec, pycan_loop):
    rng = random.Random(5)
    for _ in range(500):
        msg = _random_message(rng)
        pycan_loop.send(msg)
        written = pycan_loop.serialPortOrig.read_until(b"\r")
        events = codec.feed(written)
        assert len(events) == 1 and events[0][0] == "line", written
        kind, f, reply = codec.line(events[0][1])
        assert kind == L_FRAME and reply == b"", written
        assert f.id == msg.arbitration_id
        assert bool(f.flags & FLAG_EXTENDED) == msg.is_extended_id
        assert bool(f.flags & FLAG_REMOTE) == msg.is_remote_frame
        assert bool(f.flags & FLAG_FD) == msg.is_fd
        assert f.len == msg.dlc
        if not msg.is_remote_frame:
            assert bytes(f.data[:f.len]) == bytes(msg.data)


def test_python_can_reads_what_it_writes(codec, pycan_loop):
    rng = random.Random(6)
    for _ in range(500):
        ext = rng.random() < 0.3
        remote = rng.random() < 0.1
        fid = rng.randrange(1 << 29) if ext else rng.randrange(1 << 11)
        data = bytes(rng.randrange(9)) if remote else rng.randbytes(rng.randrange(9))
        line = codec.encode(fid, data, (FLAG_EXTENDED if ext else 0) | (FLAG_REMOTE if remote else 0))
        assert line.endswith(b"\r") and len(line) <= 27
        pycan_loop.serialPortOrig.write(line)
        msg = pycan_loop.recv(1.0)
        assert msg is not None, line
        assert (msg.arbitration_id, msg.is_extended_id, msg.is_remote_frame, msg.dlc) == \
            (fid, ext, remote, len(data))
        if not remote:
            assert bytes(msg.data) == data


def test_encode_refuses_what_a_classical_line_cannot_carry(codec):
    assert codec.encode(0x800, b"") == b""                       # beyond 11 bits
    assert codec.encode(1 << 29, b"", FLAG_EXTENDED) == b""
    assert codec.encode(0x10, b"x" * 9) == b""
    assert codec.encode(0x10, b"", FLAG_FD) == b""
    assert codec.encode(0x10, b"", FLAG_ERROR) == b""
    assert codec.encode(0x21, bytes([1, 0xAB])) == b"t0212" + b"01AB\r"


@pytest.mark.parametrize("line", [
    b"t", b"t01", b"t0118", b"t011800", b"t01180000000000000000000", b"t0119" + b"00" * 9,
    b"t8001", b"tG0010", b"t01180000000000000Z", b"T2000000000", b"T200000000" + b"0",
    b"r0119", b"r011100", b"d011" + b"G", b"x", b"?", b"Sx", b"S", b"S10", b"OO", b"V1",
    b"Z2", b"\x00\x01", b"t011-", b"!",
])
def test_malformed_or_unknown_lines_are_rejected(codec, line):
    kind, _, reply = codec.line(line)
    if line == b"!":
        assert kind == L_PORT        # the port's own lines (its '!' commands)
        return
    assert kind == L_BAD and reply == b"\a", line


def test_a_rejected_line_never_touches_the_next(codec):
    """Garbage, an over-long line and a frame line missing its last digit,
    each followed by a good frame: the good frame decodes every time."""
    good = b"t0118" + bytes(range(8)).hex().upper().encode()
    for bad in (b"\xff\xfe garbage", b"t" + b"0" * 500, b"t01180001020304050607"[:-1], b"\x00"):
        events = codec.feed(bad + b"\r" + good + b"\r")
        lines = [e for e in events if e[0] == "line"]
        assert lines[-1] == ("line", good)
        if len(bad) > LINE_MAX:
            assert ("too_long",) in events
        else:
            assert codec.line(lines[0][1])[0] == L_BAD
        kind, f, _ = codec.line(good)
        assert kind == L_FRAME and f.id == 0x011 and bytes(f.data[:8]) == bytes(range(8))


def test_mutated_lines_never_crash_and_only_valid_frames_pass(codec, pycan_loop):
    """Valid frame lines with random bytes changed, dropped or inserted, and
    raw noise, through reader and decoder: every line the codec takes as a
    classical frame is one python-can reads as the same frame."""
    rng = random.Random(7)
    stream = bytearray()
    for _ in range(800):
        line = bytearray(codec.encode(rng.randrange(0x800), rng.randbytes(rng.randrange(9)))[:-1])
        for _ in range(rng.choice([0, 0, 1, 2])):
            at = rng.randrange(len(line))
            op = rng.random()
            if op < 0.4:
                line[at] = rng.randrange(256)
            elif op < 0.7:
                del line[at]
            else:
                line.insert(at, rng.choice(b"0123456789ABCDEFt\r"))
        stream += line + b"\r"
    stream += rng.randbytes(20_000)
    frames = 0
    for ev in codec.feed(bytes(stream)):
        if ev[0] != "line":
            continue
        kind, f, _ = codec.line(ev[1])
        if kind == L_FRAME and ev[1][:1] in b"tTrR":
            frames += 1
            pycan_loop.serialPortOrig.write(ev[1] + b"\r")
            msg = pycan_loop.recv(1.0)
            assert msg is not None and msg.arbitration_id == f.id and msg.dlc == f.len, ev[1]
            assert msg.is_remote_frame or bytes(msg.data) == bytes(f.data[:f.len])
    assert frames > 150


def test_adapter_commands(m4_host):
    c = Codec(m4_host, open_=False)
    assert c.line(b"V")[::2] == (L_REPLY, b"V0101\r")
    assert c.line(b"N")[2] == b"NA386\r"
    assert c.line(b"F")[2] == b"F00\r"
    assert c.line(b"S8")[:1] == (L_REPLY,) and c.line(b"S8")[2] == b"\r"
    assert c.line(b"t0110")[0] == L_REFUSED          # a frame while closed
    assert c.line(b"L")[0] == L_REFUSED              # listen only: a node transmits
    assert c.line(b"O")[2] == b"\r" and m4_host.fw_m4test_state_open(c.state)
    assert c.line(b"O")[0] == L_REFUSED              # already open
    assert c.line(b"S6")[0] == L_REFUSED             # the bit rate only while closed
    assert c.line(b"t0110")[0] == L_FRAME
    assert c.line(b"C")[2] == b"\r" and not m4_host.fw_m4test_state_open(c.state)
    closed = Codec(m4_host, open_=False)
    m4_host.fw_m4test_state_set(closed.state, 0, 0)
    assert closed.line(b"O")[0] == L_REFUSED         # not before the port may run


def test_empty_lines_are_ignored(codec):
    """python-can writes an empty line after S<n> (no data bit rate)."""
    assert codec.feed(b"\r\r\n\r") == []
