"""The firmware core's bare-metal Cortex-M4 image (firmware/port/m4) under
QEMU, made to look exactly like the Linux firmware process (build/armfw) to
the rest of the stack.

    python -m armhil.m4 --image build/m4/armfw-m4.elf --can udp_multicast:GROUP[:PORT]
                        [--ready-fd N] [--allow-real-network] [--quiet] [ARMFW OPTIONS...]
    python -m armhil.m4 --budget-json OUT [--image ELF] [--ticks N]

The launcher takes armfw's own command line (`build/armfw --help`: --can,
--allow-real-network, --quiet, and every configuration option) plus --image
and --ready-fd, and then:

1. resolves the configuration with the Linux build itself (`armfw
   --print-boot-records OPTIONS`: the same option table, the same setters), so
   a bad option is refused with armfw's own message and exit code 2;
2. starts qemu-system-arm -M mps2-an386 -icount shift=0 with UART0 on a TCP
   server on 127.0.0.1 (a free port QEMU picks), delivers the records over the
   UART (firmware/port/m4/main.c: "!F ...", "!P ...", "!E") and compares the
   CRC-32 the image computes over its resolved configuration with the
   records' own: any difference stops the launch;
3. opens the UART with python-can's `slcan` interface (socket://127.0.0.1:PORT)
   and joins it to the bus (`Bridge`);
4. writes "ready\\n" to fd N (--ready-fd) once a frame sent on the bus would
   reach the image, and closes it;
5. runs until SIGTERM/SIGINT or the death of its parent (PR_SET_PDEATHSIG),
   then stops QEMU (which also dies with the launcher: PDEATHSIG SIGKILL).

It prints one line on stderr saying that the M4 image runs and how (the QEMU
command, machine, icount). Only loopback and the bus are ever opened.

Library: `boot_records()`, `M4Image` (QEMU + boot, a raw SLCAN line link),
`Bridge`, `closed_loop()` / `replay()` (lockstep runs against a plant, or a
recorded input), `budget()` (the MCU's figures as a dict; --budget-json
writes them).
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import re
import select
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Sequence

from armproto import ROOT, ArmhilError

from . import procs

IMAGE = ROOT / "build" / "m4" / "armfw-m4.elf"
FIRMWARE = ROOT / "build" / "armfw"
QEMU = "qemu-system-arm"
MACHINE = "mps2-an386"
#: -icount shift=0: one guest instruction is 1 ns of virtual time, so QEMU's
#: clocks (SysTick among them) follow the instruction count, run after run.
ICOUNT = "shift=0"
#: The budget's reference part: an STM32F405 at 168 MHz, one control tick at 1 kHz.
BUDGET_CORE_HZ = 168_000_000
BUDGET_RATE_HZ = 1000
CAVEAT = ("instructions, not cycles: QEMU counts guest instructions (-icount shift=0, "
          "SysTick calibrated against a loop of known length in the image); on a real "
          "Cortex-M4 loads, branches, 64-bit divisions and flash wait states take more than "
          "one cycle each, so the cycle count is higher than the instruction count")
#: A line the image's SLCAN codec always rejects (a frame line with nothing in
#: it): what the bridge sends for a datagram python-can could not decode, so
#: the image counts it as undecodable (FW_COUNTERS bad_format) as armfw does.
UNDECODABLE_LINE = b"t\r"
BOOT_TIMEOUT_S = 30.0


class M4Error(ArmhilError):
    """The image, QEMU or the launch failed."""


# ---- the configuration ---------------------------------------------------------------------

def boot_records(options: Sequence[str] = (), firmware: str | Path | None = None) -> str:
    """The configuration armfw's OPTIONS give, as boot records (`armfw
    --print-boot-records`): one "F ..."/"P ..." line each, '\\n'-terminated.
    A refused option raises M4Error with armfw's message."""
    exe = Path(firmware or os.environ.get("ARMHIL_FIRMWARE", FIRMWARE))
    if not exe.exists():
        raise M4Error(f"{exe} is missing: run `make` first")
    r = subprocess.run([str(exe), "--print-boot-records", *options], capture_output=True,
                       text=True, timeout=30)
    if r.returncode != 0:
        raise M4Error(r.stderr.strip() or f"{exe} --print-boot-records failed ({r.returncode})")
    return r.stdout


def record_value(records: str, name: str, elem: int = 0) -> int:
    """The integer of record `F name elem` (nano-SI) or `P name joint` (Q16)."""
    for line in records.splitlines():
        kind, rname, relem, value = line.split()
        if rname == name and int(relem) == elem:
            return int(value)
    raise M4Error(f"no record for {name} {elem}")


# ---- QEMU and the image's UART ---------------------------------------------------------------

def _set_pdeathsig(sig: int) -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    PR_SET_PDEATHSIG = 1
    if libc.prctl(PR_SET_PDEATHSIG, sig, 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_PDEATHSIG)")


def qemu_command(image: str | Path) -> list[str]:
    """QEMU's argv (the port 0: QEMU binds a free one and says which)."""
    return [QEMU, "-M", MACHINE, "-nographic", "-monitor", "none", "-icount", ICOUNT,
            # nodelay: without it every short line waits for a delayed ACK (~40 ms)
            "-serial", "tcp:127.0.0.1:0,server=on,wait=on,nodelay=on", "-kernel", str(image)]


class RawLink:
    """The image's UART as lines over the TCP socket QEMU serves: the boot
    phase, and direct SLCAN for tests and the budget (no python-can, no bus).
    Lines end with CR both ways; frames are t-lines (fw_slcan_encode)."""

    def __init__(self, port: int, timeout_s: float = BOOT_TIMEOUT_S) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=timeout_s)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._buf = b""
        self.lines_seen: list[str] = []     # '!' lines read while waiting for frames

    def write(self, data: bytes) -> None:
        self.sock.sendall(data)

    def read_line(self, timeout_s: float) -> str | None:
        """The next line without its CR, or "\a" for a BEL answer (Lawicel's
        error), or None after timeout_s."""
        deadline = time.monotonic() + timeout_s
        while True:
            ends = [i for i in (self._buf.find(b"\r"), self._buf.find(b"\a")) if i >= 0]
            if ends:
                cut = min(ends)
                bel = self._buf[cut:cut + 1] == b"\a"
                line, self._buf = self._buf[:cut + bel], self._buf[cut + 1:]
                return line.decode("ascii", "replace")
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self.sock], [], [], left)[0]:
                return None
            chunk = self.sock.recv(65536)
            if not chunk:
                raise M4Error("the image's UART closed (QEMU stopped?)")
            self._buf += chunk

    def expect(self, prefix: str, timeout_s: float = BOOT_TIMEOUT_S) -> str:
        """The next line starting with prefix ("!..." lines only; frames and
        CR/BEL answers on the way are skipped)."""
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            line = self.read_line(left)
            if line is None:
                break
            if line.startswith(prefix):
                return line
            if line.startswith("!"):
                self.lines_seen.append(line)
                if line.startswith("!halt"):
                    raise M4Error(f"the image halted: {line[1:]}")
        raise M4Error(f"the image did not answer {prefix!r} within {timeout_s:g} s")

    def command(self, line: str, answer: str, timeout_s: float = 10.0) -> str:
        self.write(line.encode() + b"\r")
        return self.expect(answer, timeout_s)

    def open_channel(self, timeout_s: float = 10.0) -> None:
        """SLCAN's O, as python-can sends it; the image answers CR (an empty
        line here), or BEL when it may not open (no configuration yet)."""
        self.write(b"O\r")
        answer = self.read_line(timeout_s)
        if answer != "":
            raise M4Error(f"the image refused to open the channel (answer {answer!r})")

    def send_frame(self, fid: int, data: bytes) -> None:
        self.write(b"t%03X%d%s\r" % (fid, len(data), data.hex().upper().encode()))

    def recv_frame(self, timeout_s: float) -> tuple[int, bytes] | None:
        """The next t-line as (id, data); other lines are kept ('!') or skipped."""
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            line = self.read_line(left)
            if line is None:
                return None
            if line.startswith("t") and len(line) >= 5:
                return int(line[1:4], 16), bytes.fromhex(line[5:5 + 2 * int(line[4])])
            if line.startswith("!"):
                self.lines_seen.append(line)
        return None

    def close(self) -> None:
        self.sock.close()


def parse_stats(line: str) -> dict:
    """The image's "!S ..." line as a dict of ints / lists of ints."""
    out: dict = {}
    for word in line.split()[1:]:
        key, _, value = word.partition("=")
        parts = re.split(r"[,/]", value)
        out[key] = [int(p) for p in parts] if len(parts) > 1 else int(value)
    return out


@dataclass
class M4Image:
    """QEMU running the image, booted on `records` (boot_records()).

    start() launches QEMU, waits for the image's "!boot" line, sends the
    records and checks the image's CRC-32 of its resolved configuration
    against the records'; `link` is then the raw UART (RawLink). Call
    release_uart() before opening it with python-can (QEMU serves one client
    at a time and takes the next one when the first leaves)."""

    records: str
    image: str | Path = IMAGE
    quiet_qemu: bool = False
    proc: subprocess.Popen | None = None
    port: int = 0
    link: RawLink | None = None
    boot_line: str = ""
    cfg_line: str = ""
    _stderr_thread: threading.Thread | None = field(default=None, repr=False)
    _stopping: bool = field(default=False, repr=False)

    @property
    def command(self) -> list[str]:
        return qemu_command(self.image)

    @property
    def crc32(self) -> int:
        return zlib.crc32(self.records.encode())

    def start(self) -> "M4Image":
        """launch(), then configure()."""
        self.launch()
        try:
            self.configure()
        except BaseException:
            self.stop()
            raise
        return self

    def launch(self) -> "M4Image":
        """QEMU running, the UART connected (`link`), the image's "!boot" line read."""
        if shutil.which(QEMU) is None:
            raise M4Error(f"{QEMU} is not installed (apt-get install qemu-system-arm)")
        if not Path(self.image).exists():
            raise M4Error(f"{self.image} is missing: run `make m4`")
        self.proc = subprocess.Popen(self.command, stdin=subprocess.DEVNULL,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                     preexec_fn=lambda: _set_pdeathsig(signal.SIGKILL))
        try:
            self._connect()
        except BaseException:
            self.stop()
            raise
        return self

    def _connect(self) -> None:
        first = self.proc.stderr.readline().decode(errors="replace")
        m = re.search(r"disconnected:tcp:127\.0\.0\.1:(\d+)", first)
        if m is None:
            rest = self.proc.stderr.read().decode(errors="replace") if self.proc.poll() else ""
            raise M4Error(f"QEMU did not start: {(first + rest).strip()}")
        self.port = int(m.group(1))
        self._stderr_thread = threading.Thread(target=self._drain_stderr, daemon=True)
        self._stderr_thread.start()
        self.link = RawLink(self.port)
        self.boot_line = self.link.expect("!boot")

    def configure(self) -> None:
        """Sends the records and "!E"; checks the image's CRC-32 of the
        configuration it then runs on against the records'."""
        lines = [f"!{line}\r".encode() for line in self.records.splitlines()]
        self.link.write(b"".join(lines) + b"!E\r")
        try:
            self.cfg_line = self.link.expect("!cfg ok")
        except M4Error as e:
            why = "; ".join(x[1:] for x in self.link.lines_seen
                            if x.startswith(("!cfg refused", "!refused")))
            raise M4Error(f"the image refused its configuration: {why or e}") from None
        got = re.search(r"crc32=([0-9A-F]{8})", self.cfg_line)
        if got is None or int(got.group(1), 16) != self.crc32:
            raise M4Error(f"the image's configuration differs from the Linux build's: its "
                          f"CRC-32 is {got.group(1) if got else '?'}, the records' "
                          f"{self.crc32:08X}")

    def _drain_stderr(self) -> None:
        for raw in iter(self.proc.stderr.readline, b""):
            if not self.quiet_qemu and not self._stopping:      # not its "terminating on signal"
                sys.stderr.write(f"qemu: {raw.decode(errors='replace')}")

    def release_uart(self) -> None:
        if self.link is not None:
            self.link.close()
            self.link = None

    def reconnect(self) -> RawLink:
        self.release_uart()
        self.link = RawLink(self.port)
        return self.link

    def stats(self) -> dict:
        """The image's figures ("!S") over the raw link."""
        return parse_stats(self.link.command("!S", "!S "))

    def dump(self) -> list[str]:
        """The image's configuration as records ("!D"), rendered from its fields."""
        self.link.write(b"!D\r")
        out = []
        while True:
            line = self.link.read_line(10.0)
            if line is None:
                raise M4Error("no answer to !D")
            if line.startswith("!D end"):
                return out
            if line.startswith(("!F ", "!P ")):
                out.append(line[1:])

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self) -> None:
        self.release_uart()
        self._stopping = True
        if self.proc is not None:
            procs.stop([self.proc], timeout_s=5.0)

    def __enter__(self) -> "M4Image":
        return self.start() if self.proc is None else self

    def __exit__(self, *exc) -> None:
        self.stop()


def open_slcan(port: int):
    """python-can's slcan interface on the image's UART: C, S8 and O as an
    adapter gets them. It waits for the image's answer to V, so that every
    frame sent after it returns reaches an open channel."""
    import can

    bus = can.Bus(interface="slcan", channel=f"socket://127.0.0.1:{port}", bitrate=1_000_000,
                  sleep_after_open=0)
    # pyserial's socket:// leaves Nagle on: each short line would wait for
    # the previous one's ACK. Its socket is a private attribute (pyserial
    # 3.5, pinned).
    bus.serialPortOrig._socket.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    if bus.get_version(timeout=10.0) == (None, None):
        bus.shutdown()
        raise M4Error("the image did not answer V over slcan")
    return bus


# ---- the bridge ------------------------------------------------------------------------------

def parse_can_spec(spec: str) -> tuple[str, str, int | None]:
    """armfw's --can SPEC: ("udp_multicast", group, port) or ("socketcan", ifname, None)."""
    kind, _, rest = spec.partition(":")
    if kind == "udp_multicast" and rest:
        group, _, port = rest.partition(":")
        try:
            return kind, group, int(port) if port else None
        except ValueError:
            raise M4Error(f"--can {spec}: bad port") from None
    if kind == "socketcan" and rest:
        return kind, rest, None
    raise M4Error(f"--can {spec}: expected udp_multicast:GROUP[:PORT] or socketcan:IFNAME")


class Bridge:
    """Joins the image's SLCAN link (a python-can slcan bus) to the project's
    bus so that the image's core sees exactly the frames armfw's core sees.

    Why a loop of its own and not can.bridge: python-can's udp_multicast hands
    a bus its own datagrams back, and armfw drops its own in the kernel; armfw
    also filters in the kernel to the frames its core reads
    (fw_ctrl_rx_filter: this node's ids and the e-stop of node 0) and lets
    anything the filter cannot read through; and it counts an undecodable
    datagram. So, on udp_multicast: the bus is armproto.bus.open_bus (the
    isolation guard, python-can's sockets), with armproto.pycan_wire's kernel
    filter for the same pairs that also drops our own datagrams by their
    source port, and no user-space filter; frames go out through a socket of
    our own bound to 127.0.0.1 (its port is that source port), as armfw's
    do. A datagram python-can cannot decode becomes UNDECODABLE_LINE; an
    error frame of this node too (SLCAN has no error frames; the core counts
    both alike), another node's goes as a data frame (the core ignores other
    nodes' frames whatever their flags). On socketcan the kernel does all of
    it (no own frames, CAN_RAW_FILTER)."""

    def __init__(self, slcan_bus, spec: str, node: int, allow_real_network: bool = False) -> None:
        from armproto import bus as abus
        from armproto.dbc import NODE_MASK, db

        self.slcan = slcan_bus
        self.node = node
        self.node_mask = NODE_MASK
        estop = db().get_message_by_name("ESTOP").frame_id
        pairs = [(node & NODE_MASK, NODE_MASK), (estop, 0x7FF)]
        self.kind, channel, port = parse_can_spec(spec)
        self.tx: socket.socket | None = None
        self.stop_event = threading.Event()
        self.error: BaseException | None = None
        self.to_image = self.to_bus = self.undecodable = 0
        if self.kind == "udp_multicast":
            from armproto import pycan_wire

            kw = {"port": port} if port is not None else {}
            self.bus = abus.open_bus("udp_multicast", channel, allow_real_network, fd=True, **kw)
            mc = self.bus._multicast                     # python-can 4.6 (pinned)
            self.dest = mc._send_destination
            self.tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
            self.tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
            self.tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF,
                               socket.inet_aton("127.0.0.1"))
            self.tx.bind(("127.0.0.1", 0))
            pycan_wire.attach_filter(mc._socket, pycan_wire.id_filter_program(
                pairs, drop_src_port=self.tx.getsockname()[1]))
            self._pack = pycan_wire.pack_message
        else:
            filters = [{"can_id": i, "can_mask": m} for i, m in pairs]
            self.bus = abus.open_bus("socketcan", channel, can_filters=filters)
        self.threads = [threading.Thread(target=self._guard, args=(f,), daemon=True)
                        for f in (self._bus_to_image, self._image_to_bus)]

    def start(self) -> "Bridge":
        for t in self.threads:
            t.start()
        return self

    def _guard(self, fn: Callable[[], None]) -> None:
        try:
            fn()
        except BaseException as e:          # noqa: BLE001 - reported by the launcher
            if not self.stop_event.is_set():
                self.error = e
                self.stop_event.set()

    def _ours(self, fid: int) -> bool:
        return (fid & self.node_mask) == (self.node & self.node_mask) or fid == 0

    def _bus_to_image(self) -> None:
        import can

        while not self.stop_event.is_set():
            try:
                msg = self.bus.recv(0.1)
            except can.CanOperationError:
                self.undecodable += 1
                self.slcan.serialPortOrig.write(UNDECODABLE_LINE)
                continue
            if msg is None:
                continue
            if msg.is_error_frame and self._ours(msg.arbitration_id):
                self.undecodable += 1
                self.slcan.serialPortOrig.write(UNDECODABLE_LINE)
                continue
            self.slcan.send(msg)
            self.to_image += 1

    def _image_to_bus(self) -> None:
        while not self.stop_event.is_set():
            msg = self.slcan.recv(0.1)
            if msg is None:
                continue
            if self.tx is not None:
                self.tx.sendto(self._pack(msg), self.dest)
            else:
                self.bus.send(msg)
            self.to_bus += 1

    def stop(self) -> None:
        self.stop_event.set()
        for t in self.threads:
            if t.is_alive():
                t.join(timeout=2.0)
        self.bus.shutdown()
        if self.tx is not None:
            self.tx.close()


# ---- the launcher ----------------------------------------------------------------------------

def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m armhil.m4",
        description="Run the firmware's Cortex-M4 image under QEMU as armfw runs: on a CAN bus, "
                    "with armfw's options. Every option not listed here is armfw's "
                    "(build/armfw --help) and goes to `armfw --print-boot-records`.")
    p.add_argument("--image", default=str(IMAGE), help="the image (default build/m4/armfw-m4.elf)")
    p.add_argument("--can", help="udp_multicast:GROUP[:PORT] or socketcan:IFNAME (as armfw)")
    p.add_argument("--ready-fd", type=int, help="write 'ready\\n' to this fd once frames reach "
                   "the image, then close it")
    p.add_argument("--allow-real-network", action="store_true")
    p.add_argument("--quiet", action="store_true", help="no start-up and summary lines "
                   "(the line saying that the M4 image runs is always printed)")
    p.add_argument("--firmware", help="the Linux build that resolves the options (build/armfw)")
    p.add_argument("--budget-json", metavar="OUT", help="run the budget scenario, write its "
                   "figures as JSON to OUT (no bus needed) and exit")
    p.add_argument("--ticks", type=int, default=2500, help="--budget-json: lockstep ticks "
                   "(both goals are reached by then)")
    p.add_argument("--debug", action="store_true", help="tracebacks")
    return p


def describe(image: str | Path, cmd: Sequence[str]) -> str:
    return (f"armhil.m4: running the Cortex-M4 image {image} under QEMU (machine {MACHINE}, "
            f"-icount {ICOUNT}: one instruction = 1 ns of virtual time, deterministic): "
            + " ".join(cmd))


def _write_ready(fd: int | None) -> None:
    if fd is None:
        return
    try:
        os.write(fd, b"ready\n")
    finally:
        os.close(fd)


def run(args, options: list[str]) -> int:
    if not args.can:
        print("armhil.m4: --can SPEC is required (udp_multicast:GROUP[:PORT] or socketcan:IFNAME)",
              file=sys.stderr)
        return 2
    parent = os.getppid()
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    # the parent's death is a SIGTERM too; it may have died before this line
    _set_pdeathsig(signal.SIGTERM)
    if os.getppid() != parent:
        return 1
    parse_can_spec(args.can)
    try:
        records = boot_records(options, args.firmware)
    except M4Error as e:
        print(str(e), file=sys.stderr)
        return 2
    node = record_value(records, "node_id") // 10**9
    lockstep = record_value(records, "lockstep") != 0
    rate = record_value(records, "rate_hz") // 10**9
    image = M4Image(records, args.image)
    bridge = slcan = None
    print(describe(args.image, image.command), file=sys.stderr, flush=True)
    try:
        image.start()
        image.release_uart()
        slcan = open_slcan(image.port)
        bridge = Bridge(slcan, args.can, node, args.allow_real_network).start()
        if not args.quiet:
            print(f"armhil.m4: node {node}, {'lockstep' if lockstep else 'real time'} at {rate} Hz, "
                  f"on {args.can}; configuration CRC-32 {image.crc32:08X} matches armfw's",
                  file=sys.stderr, flush=True)
        _write_ready(args.ready_fd)
        while not stop.wait(0.2):
            if not image.alive():
                raise M4Error(f"QEMU exited ({image.proc.returncode})")
            if bridge.stop_event.is_set():
                raise M4Error(f"the bridge stopped: {bridge.error!r}")
    finally:
        if bridge is not None:
            bridge.stop()
        if slcan is not None:
            slcan.shutdown()
        summary = None
        if bridge is not None and image.alive() and not args.quiet:
            try:
                summary = image.reconnect() and image.stats()
            except (OSError, M4Error):
                summary = None
        image.stop()
        if summary is not None and bridge is not None:
            print(f"armhil.m4: stopped: {summary['frames'][0]} frames in, {summary['frames'][1]} "
                  f"out, {summary['lines'][1]} lines rejected, {bridge.undecodable} undecodable "
                  f"from the bus, {summary['send_errors']} send errors, "
                  f"{summary['deadline_misses']} deadline misses", file=sys.stderr)
    return 0


# ---- lockstep runs and the budget ------------------------------------------------------------

@dataclass
class Tick:
    """One lockstep tick of a closed loop: what was sent (host frames, then
    the encoder frame) and what the firmware answered, up to and including
    the torque for this tick, in order."""
    k: int
    sent: list[tuple[int, bytes]]
    answered: list[tuple[int, bytes]]


class SetPointFollower:
    """A stand-in plant for a run that needs no physics (the budget; armhil
    never imports the PyBullet plant, sim_bridge): every joint is where the
    firmware's last SETPOINT_TRACE put it, i.e. tracking that is perfect and
    a trace period late, from configs/robot.toml's home pose. The firmware
    does the same work per step as against the real plant: trajectory,
    PIDs, gravity, goal tracking (goals are reached)."""

    def __init__(self, node: int = 1, home: Sequence[float] | None = None) -> None:
        from armproto import config
        from armproto.dbc import db

        self.q = list(home if home is not None else config.robot()["home"]["q_rad"])
        self._sp = db().get_message_by_name("SETPOINT_TRACE")
        self._sp_id = self._sp.frame_id | node

    def joint_angles(self) -> tuple[float, float, float]:
        return tuple(self.q)

    def step(self, torques, brake: bool = False) -> None:
        pass

    def observe(self, fid: int, data: bytes) -> None:
        if fid == self._sp_id:
            sp = self._sp.decode(bytes(data), decode_choices=False)
            self.q = [sp["SP_Q0"], sp["SP_Q1"], sp["SP_Q2"]]


def closed_loop(send: Callable[[int, bytes], None], recv: Callable[[float], tuple | None],
                ticks: int, node: int = 1, events: dict[int, list[tuple[int, bytes]]] | None = None,
                plant=None, timeout_s: float = 10.0,
                before_tick: Callable[[int], None] | None = None) -> list[Tick]:
    """A lockstep run against a plant: each tick sends events[k] (host
    frames), then the encoder frame of the plant's joints, reads the
    firmware's frames until the torque carrying tick k, and steps the plant
    with it. `plant` has joint_angles() and step(torques, brake) (the
    PyBullet plant, sim_bridge.plant.Plant, which a caller outside armhil
    passes) and optionally observe(id, data) for every firmware frame; by
    default a SetPointFollower. `send(id, data)` and `recv(timeout) -> (id,
    data) | None` are the link (RawLink, or a bus); frames that are not the
    firmware's are skipped. before_tick(k), if given, runs before tick k's
    frames go out."""
    from armproto import codec as fastcodec
    from armproto.dbc import db
    from armproto.ticks import TICK_MOD

    plant = SetPointFollower(node) if plant is None else plant
    observe = getattr(plant, "observe", None)
    enc_msg = db().get_message_by_name("ENCODER_FEEDBACK")
    tq_msg = db().get_message_by_name("TORQUE_SETPOINT")
    enc = fastcodec.for_message("ENCODER_FEEDBACK")
    enc_id, tq_id = enc_msg.frame_id | node, tq_msg.frame_id | node
    fw_ids = {m.frame_id | node for m in db().messages if "FIRMWARE" in m.senders}
    lo, hi = enc_msg.get_signal_by_name("ENC_Q0").minimum, enc_msg.get_signal_by_name("ENC_Q0").maximum
    run: list[Tick] = []
    for k in range(ticks):
        if before_tick is not None:
            before_tick(k)
        sent = list((events or {}).get(k, []))
        q = [min(max(x, lo), hi) for x in plant.joint_angles()]
        sent.append((enc_id, enc.encode({"ENC_TICK": k % TICK_MOD, "ENC_Q0": q[0],
                                         "ENC_Q1": q[1], "ENC_Q2": q[2]})))
        for fid, data in sent:
            send(fid, data)
        answered = []
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            got = recv(left) if left > 0 else None
            if got is None:
                raise M4Error(f"no TORQUE_SETPOINT for tick {k} within {timeout_s:g} s")
            fid, data = got
            if fid not in fw_ids:
                continue
            answered.append((fid, bytes(data)))
            if observe is not None:
                observe(fid, data)
            if fid == tq_id:
                tq = tq_msg.decode(bytes(data), decode_choices=False)
                if tq["TQ_TICK"] == k % TICK_MOD:
                    break
        plant.step([tq["TQ_TAU0"], tq["TQ_TAU1"], tq["TQ_TAU2"]], brake=bool(tq["TQ_BRAKE"]))
        run.append(Tick(k, sent, answered))
    return run


def replay(send: Callable[[int, bytes], None], recv: Callable[[float], tuple | None],
           ticks: Sequence[Tick], node: int = 1, timeout_s: float = 10.0) -> list[Tick]:
    """The frames a firmware answers to a recorded run's inputs (each Tick's
    `sent`, the encoder frame last), tick by tick, open loop: the run of
    another build on the same input, to compare frame for frame. Frames a
    firmware sends after a tick's torque come in the next tick's `answered`,
    for every build alike."""
    from armproto.dbc import db
    from armproto.ticks import TICK_MOD

    tq_id = db().get_message_by_name("TORQUE_SETPOINT").frame_id | node
    fw_ids = {m.frame_id | node for m in db().messages if "FIRMWARE" in m.senders}
    out: list[Tick] = []
    for t in ticks:
        for fid, data in t.sent:
            send(fid, data)
        answered = []
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            got = recv(left) if left > 0 else None
            if got is None:
                raise M4Error(f"no TORQUE_SETPOINT for tick {t.k} within {timeout_s:g} s")
            fid, data = got
            if fid not in fw_ids:
                continue
            answered.append((fid, bytes(data)))
            if fid == tq_id and data[0] & (TICK_MOD - 1) == t.k % TICK_MOD:
                break
        out.append(Tick(t.k, list(t.sent), answered))
    return out


#: The budget scenario: enable, a point-to-point goal (joint-space quintic),
#: then a Cartesian line from there (the line is checked against the
#: workspace sample by sample at acceptance: the costliest frame).
GOAL_M = (1.2, 0.5, 1.4)
LINE_GOAL_M = (1.2, -0.5, 1.4)
LINE_AT = 1100


def scenario_events(node: int = 1, goal_m=GOAL_M, enable_at: int = 2, goal_at: int = 10,
                    line_goal_m=None, line_at: int = LINE_AT) -> dict[int, list[tuple[int, bytes]]]:
    """The fixed scenario's host frames: enable, one Cartesian goal, and
    optionally a second one along a straight line."""
    from armproto.dbc import codes, encode

    enable = encode("COMMAND", node, CMD_CODE=codes("COMMAND", "CMD_CODE")["enable"], CMD_SEQ=1)
    branch = codes("CART_GOAL", "GOAL_BRANCH")["nearest"]

    def goal(xyz, goal_id, line):
        g = encode("CART_GOAL", node, GOAL_X=xyz[0], GOAL_Y=xyz[1], GOAL_Z=xyz[2],
                   GOAL_ID=goal_id, GOAL_BRANCH=branch, GOAL_LINE=int(line), GOAL_MOVE_TIME=0)
        return [(g.arbitration_id, bytes(g.data))]

    ev = {enable_at: [(enable.arbitration_id, bytes(enable.data))], goal_at: goal(goal_m, 7, False)}
    if line_goal_m is not None:
        ev[line_at] = goal(line_goal_m, 8, True)
    return ev


def goals_reached(run: Iterable[Tick], node: int = 1) -> set[int]:
    """The goal ids a GOAL_STATUS of the run said were reached."""
    from armproto.dbc import codes, decode_fields

    want = codes("GOAL_STATUS", "GS_STATUS")["reached"]
    ids = set()
    for t in run:
        for fid, data in t.answered:
            got = decode_fields(fid, data, node)
            if got is not None and got[0] == "GOAL_STATUS" and got[1]["GS_STATUS"] == want:
                ids.add(got[1]["GS_GOAL_ID"])
    return ids


def goal_reached(run: Iterable[Tick], node: int = 1) -> bool:
    """Did a GOAL_STATUS of the run say "reached"?"""
    return bool(goals_reached(run, node))


def _size(image: str | Path) -> dict:
    tool = shutil.which("arm-none-eabi-size") or "arm-none-eabi-size"
    out = subprocess.run([tool, "-A", str(image)], capture_output=True, text=True, check=True).stdout
    sec = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[1].isdigit():
            sec[parts[0]] = int(parts[1])
    flash = sum(sec.get(s, 0) for s in (".vectors", ".text", ".ARM.exidx", ".data"))
    return {"flash_bytes": flash, "ram_bytes": sum(sec.get(s, 0) for s in (".data", ".bss", ".stack")),
            "stack_bytes": sec.get(".stack", 0), "sections": sec,
            "part": "STM32F405RG: 1048576 bytes flash, 131072 bytes SRAM (link.ld)"}


def stack_usage_worst(root: str | Path | None = None) -> dict:
    """The largest -fstack-usage frame of the image's code (the port's
    objects and the core compiled for it, build/m4/obj and build/m4/su)."""
    base = Path(root) if root else IMAGE.parent
    worst = {"function": None, "bytes": -1, "kind": None}
    for su in sorted([*base.glob("obj/*.su"), *base.glob("su/*.su")]):
        for line in su.read_text().splitlines():
            where, size, kind = line.rsplit("\t", 2)
            if int(size) > worst["bytes"]:
                worst = {"function": where, "bytes": int(size), "kind": kind}
    return worst


def _figures(span: list[int], per_count: float) -> dict:
    n, total, worst = span
    return {"n": n, "mean_counts": total / n if n else None, "worst_counts": worst,
            "mean_instructions": round(total / n * per_count) if n else None,
            "worst_instructions": round(worst * per_count)}


def budget(image: str | Path = IMAGE, ticks: int = 2500, options: Sequence[str] = (),
           firmware: str | Path | None = None) -> dict:
    """The MCU's budget from a fixed lockstep scenario (the default
    configuration; enable, a point-to-point Cartesian goal, then a Cartesian
    line from there at tick LINE_AT; `ticks` control steps against a
    SetPointFollower), driven over the image's UART directly: instructions per
    control tick (mean, worst) and per goal (CART_GOAL: IK, workspace, plan;
    the line's samples checked), against a 168 MHz part at 1 kHz; flash, RAM,
    the painted stack's deepest use and the worst -fstack-usage frame."""
    records = boot_records(["--lockstep", *options], firmware)
    node = record_value(records, "node_id") // 10**9
    snapshot: dict = {}
    with M4Image(records, image, quiet_qemu=True) as m4:
        link = m4.link
        link.open_channel()
        link.command("!R", "", 10.0)

        def before(k: int) -> None:
            if k == LINE_AT:                   # the first goal's figures, alone
                snapshot.update(m4.stats())

        run = closed_loop(link.send_frame, link.recv_frame, ticks, node,
                          scenario_events(node, line_goal_m=LINE_GOAL_M), before_tick=before)
        st = m4.stats()
    instr, counts = st["cal"]
    per_count = instr / counts
    per_tick = BUDGET_CORE_HZ // BUDGET_RATE_HZ
    n0, sum0, max0 = snapshot["goal"]
    n1, sum1, _ = st["goal"]
    tick = _figures(st["enc"], per_count)
    goal = _figures([n0, sum0, max0], per_count)
    line = _figures([n1 - n0, sum1 - sum0, sum1 - sum0], per_count)
    reached = goals_reached(run, node)

    def pct(instructions):
        return round(100 * instructions / per_tick, 3)

    return {
        "scenario": {"ticks": ticks, "mode": "lockstep", "goal_m": list(GOAL_M),
                     "line_goal_m": list(LINE_GOAL_M), "line_at_tick": LINE_AT,
                     "goal_reached": 7 in reached, "line_goal_reached": 8 in reached,
                     "command": "python -m armhil.m4 --budget-json OUT"},
        "calibration": {"loop_instructions": instr, "counts": counts,
                        "instructions_per_count": per_count},
        "tick": tick, "goal": goal, "line_goal": line,
        "budget": {"core_hz": BUDGET_CORE_HZ, "rate_hz": BUDGET_RATE_HZ,
                   "instructions_per_tick": per_tick,
                   "tick_mean_pct": pct(tick["mean_instructions"]),
                   "tick_worst_pct": pct(tick["worst_instructions"]),
                   "goal_pct": pct(goal["worst_instructions"]),
                   "line_goal_pct": pct(line["worst_instructions"])},
        "memory": _size(image),
        "stack": {"painted_used_bytes": st["stack"][0], "size_bytes": st["stack"][1],
                  "stack_usage_worst": stack_usage_worst(Path(image).parent)},
        "caveat": CAVEAT,
    }


def main(argv: Sequence[str] | None = None) -> int:
    args, options = _parser().parse_known_args(argv)
    try:
        if args.budget_json:
            figures = budget(args.image, args.ticks, options, args.firmware)
            Path(args.budget_json).write_text(json.dumps(figures, indent=2) + "\n")
            t, b = figures["tick"], figures["budget"]
            print(f"armhil.m4: tick {t['mean_instructions']} instructions mean, "
                  f"{t['worst_instructions']} worst ({b['tick_worst_pct']} % of "
                  f"{b['instructions_per_tick']}); goal {figures['goal']['worst_instructions']}, "
                  f"line goal {figures['line_goal']['worst_instructions']} ({b['line_goal_pct']} %); "
                  f"written to {args.budget_json}", file=sys.stderr)
            return 0
        return run(args, options)
    except ArmhilError as e:
        if args.debug:
            raise
        print(f"armhil.m4: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
