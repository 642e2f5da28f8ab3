"""The M4 image under QEMU, over its UART directly (armhil.m4.M4Image's raw
link): its boot configuration is the Linux build's, a refused one halts it,
a corrupted SLCAN line is rejected and counted while the next frame is
applied, and in real time it faults safe when the UART goes quiet."""

from __future__ import annotations

import re
import subprocess
import time

import pytest

from armhil import m4
from armproto.dbc import codes, db, decode_fields, encode

from helpers import ROOT, built

pytestmark = pytest.mark.stack

NODE = 1
OPTION_SETS = [
    ["--lockstep"],
    ["--node", "3", "--rate", "500", "--kp", "123.456,200,7.25", "--i-clamp", "50",
     "--payload", "2.5", "--no-gravity-comp", "--feedforward", "--floor", "-0.25"],
    ["--effort", "1000,1000,1000", "--i-clamp", "900,900,900", "--lockstep"],
]


def _frame(name: str, **sig) -> tuple[int, bytes]:
    msg = encode(name, NODE, **sig)
    return msg.arbitration_id, bytes(msg.data)


def _encoder(k: int, q=(0.0, 0.3, -0.2)) -> tuple[int, bytes]:
    return _frame("ENCODER_FEEDBACK", ENC_TICK=k % 128, ENC_Q0=q[0], ENC_Q1=q[1], ENC_Q2=q[2])


ENABLE = _frame("COMMAND", CMD_CODE=codes("COMMAND", "CMD_CODE")["enable"], CMD_SEQ=1)


def _decoded(frames):
    return [d for fid, data in frames if (d := decode_fields(fid, data, NODE)) is not None]


@pytest.mark.parametrize("options", OPTION_SETS, ids=lambda o: " ".join(o))
def test_boot_configuration_is_the_linux_builds(m4_image, options):
    """The image's own rendering of the configuration it runs on ("!D") is
    armfw --print-boot-records, line for line; its CRC-32 was checked at boot."""
    records = m4.boot_records(options)
    img = m4_image(records)
    assert re.search(r"crc32=%08X" % img.crc32, img.cfg_line)
    assert img.dump() == records.splitlines()


def test_a_refused_configuration_is_reported_and_halts(m4_image):
    records = m4.boot_records([]) + "F status_hz 0 1000000000000\nF rate_hz 0 500000000000\n"
    with pytest.raises(m4.M4Error, match=r"status_hz - above rate_hz"):
        m4_image(records)


def test_a_refused_record_is_reported_and_halts(m4_elf):
    img = m4.M4Image(m4.boot_records([]) + "F rate_hz 0 5000000000\n", m4_elf, quiet_qemu=True)
    with pytest.raises(m4.M4Error, match=r"refused") as e:
        img.start()
    assert "out of range: F rate_hz 0 5000000000" in str(e.value)
    img.stop()


def test_halted_image_stays_silent(m4_elf):
    """After !halt the image answers nothing at all, frames included."""
    img = m4.M4Image("", m4_elf, quiet_qemu=True).launch()
    try:
        link = img.link
        link.write(b"!F status_hz 0 1000000000000\r!F rate_hz 0 500000000000\r!E\r")
        assert link.expect("!halt", 10).startswith("!halt configuration refused")
        link.write(b"O\r" + b"t0118%s\r" % (b"00" * 8) + b"V\r!S\r")
        assert link.read_line(1.0) is None
    finally:
        img.stop()


def test_corrupted_lines_are_rejected_counted_and_the_next_frame_applied(m4_image):
    img = m4_image(m4.boot_records(["--lockstep"]))
    link = img.link
    link.open_channel()
    bad = [b"t0118000000\r",                        # too short for its length digit
           b"t01180000000000000G00\r",              # a bad hex digit
           b"\x00\xff\x13 noise \r",                # not a line of this protocol
           b"X" * 400 + b"\r",                      # longer than any line
           m4.UNDECODABLE_LINE]                     # what the bridge sends for a bad datagram
    answered = []
    for k in range(600):
        if k == 1:
            link.send_frame(*ENABLE)
        if k == 5:
            link.write(b"".join(bad))
        link.send_frame(*_encoder(k))
        while True:
            got = link.recv_frame(10.0)
            assert got is not None, f"no answer to tick {k}"
            answered.append(got)
            d = decode_fields(*got, NODE)
            if d and d[0] == "TORQUE_SETPOINT" and d[1]["TQ_TICK"] == k % 128:
                break
    st = img.stats()
    assert st["lines"][1] == len(bad)                    # the port's count
    frames = _decoded(answered)
    # each rejected line reached the core's bad_format (FW_COUNTERS page 1)
    pages = [s for n, s in frames if n == "FW_COUNTERS" and s["FC_PAGE"] == 1]
    assert pages and pages[-1]["FC_BAD_FORMAT"] == len(bad)
    status = [s for n, s in frames if n == "FW_STATUS"]
    assert status[-1]["FS_STATE"] == codes("FW_STATUS", "FS_STATE")["enabled"]
    assert status[-1]["FS_FRAMES_REJECTED"] == len(bad)
    assert "!refused" not in " ".join(link.lines_seen)


def test_realtime_faults_safe_when_the_uart_goes_quiet(m4_image):
    """Real time at 1 kHz on SysTick: encoder frames, enable, then silence:
    the core faults (ENCODER_TIMEOUT) and every torque frame after it is zero
    with the brake on. (A 100 ms timeout rather than the default 20 ms: the
    emulated UART's hiccups must not fault the arm before the silence.)"""
    records = m4.boot_records(["--encoder-timeout-ms", "100"])
    assert m4.record_value(records, "lockstep") == 0
    img = m4_image(records)
    link = img.link
    link.open_channel()
    for k in range(60):
        if k == 5:
            link.send_frame(*ENABLE)
        link.send_frame(*_encoder(k))
        time.sleep(0.005)
    got = []
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        f = link.recv_frame(0.2)
        if f is not None:
            got.append(f)
    frames = _decoded(got)
    faults = codes("FW_STATUS", "FS_FAULT")
    state = codes("FW_STATUS", "FS_STATE")
    acks = [s for n, s in frames if n == "COMMAND_ACK"]
    assert acks and acks[0]["CA_STATE"] == state["enabled"]
    torques = [s for n, s in frames if n == "TORQUE_SETPOINT"]
    driving = [i for i, t in enumerate(torques) if t["TQ_BRAKE"] == 0]
    assert driving, "the arm never ran enabled"
    status = [s for n, s in frames if n == "FW_STATUS"]
    assert status[-1]["FS_STATE"] == state["fault"]
    assert status[-1]["FS_FAULT"] == faults["encoder_timeout"]
    tail = torques[driving[-1] + 1:]
    assert len(tail) > 100 and all(t["TQ_BRAKE"] == 1 and t["TQ_TAU0"] == t["TQ_TAU1"] ==
                                   t["TQ_TAU2"] == 0 for t in tail)
    assert img.stats()["tick"][0] > 200                  # SysTick ran the ticks


def test_the_port_s_frame_ids_are_the_dbcs():
    """main.c measures encoder frames and goals apart by their base ids."""
    src = (ROOT / "firmware" / "port" / "m4" / "main.c").read_text()
    for name, macro in (("ENCODER_FEEDBACK", "FW_M4_ENCODER_FEEDBACK_BASE"),
                        ("CART_GOAL", "FW_M4_CART_GOAL_BASE")):
        value = int(re.search(rf"#define {macro}\s+(0x[0-9A-Fa-f]+)u", src).group(1), 16)
        assert value == db().get_message_by_name(name).frame_id


def test_nothing_may_pull_in_a_heap(tmp_path, m4_elf):
    """An allocator cannot be linked into the image: as mk/m4.mk links
    (-nostdlib, newlib's libc, no syscall layer) _sbrk is missing; and with a
    syscall layer and a heap end supplied, link.ld's ASSERT still fails it."""
    src = tmp_path / "heap.c"
    src.write_text("#include <stdlib.h>\nvoid *fw_m4_heap_user(void) { return malloc(4); }\n"
                   "int main(void) { return fw_m4_heap_user() != 0; }\n"
                   "void fw_m4_reset(void) { main(); }\n")
    base = ["arm-none-eabi-gcc", "-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=soft", "-nostartfiles",
            "-T", str(ROOT / "firmware/port/m4/link.ld"), "-Wl,--gc-sections",
            "-o", str(tmp_path / "heap.elf"), str(src)]
    r = subprocess.run([*base, "-nostdlib", "-lc", "-lgcc"], capture_output=True, text=True)
    assert r.returncode != 0 and "undefined reference to `_sbrk'" in r.stderr, r.stderr
    r = subprocess.run([*base, "-Wl,--defsym=end=0x20010000", "-lc", "-lgcc", "-lnosys"],
                       capture_output=True, text=True)
    assert r.returncode != 0 and "armfw-m4 has no heap" in r.stderr, r.stderr


def test_image_size_and_stack_figures(m4_elf):
    sizes = m4.image_size(m4_elf)
    assert 0 < sizes["flash_bytes"] < 1 << 20 and 0 < sizes["ram_bytes"] < 128 << 10
    worst = m4.stack_usage_worst(built("m4"))
    assert worst["function"] and 0 < worst["bytes"] < sizes["stack_bytes"]
