"""The Linux port's CAN link from Python: build/port_probe (and its ASan
twin) in `link` mode, one command line in and one line out, and the
fw_can_frame_t layout for the codec library's ctypes calls."""

from __future__ import annotations

import ctypes
import subprocess
from pathlib import Path

from . import BUILD

PROBE = BUILD / "port_probe"
PROBE_ASAN = BUILD / "port_probe_asan"
CODEC_LIB = BUILD / "libpycan_msgpack.so"

FLAG_EXTENDED, FLAG_REMOTE, FLAG_FD, FLAG_ERROR = 0x01, 0x02, 0x04, 0x08


def flags_of(msg) -> int:
    """fw_can_frame_t's flags of a python-can message."""
    return ((FLAG_EXTENDED if msg.is_extended_id else 0) | (FLAG_REMOTE if msg.is_remote_frame else 0)
            | (FLAG_FD if msg.is_fd else 0) | (FLAG_ERROR if msg.is_error_frame else 0))


def probe_open(spec: str, *extra: str) -> tuple[int, str]:
    """Open the link `spec` in build/port_probe and quit: (exit code, its first line)."""
    r = subprocess.run([str(PROBE), "link", spec, *extra], input="quit\n",
                       capture_output=True, text=True, timeout=10)
    return r.returncode, r.stdout.strip().splitlines()[0] if r.stdout.strip() else r.stderr


class FwCanFrame(ctypes.Structure):
    """fw_can_frame_t (firmware/core/include/fw/can_frame.h)."""
    _fields_ = [("id", ctypes.c_uint32), ("len", ctypes.c_uint8),
                ("flags", ctypes.c_uint8), ("data", ctypes.c_uint8 * 64)]


class LinkProbe:
    """build/port_probe in `link` mode: one command line in, one line out."""

    def __init__(self, spec: str, allow_real_network: bool = False, probe: Path = PROBE):
        args = [str(probe), "link", spec] + (["--allow-real-network"] if allow_real_network else [])
        self.proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, bufsize=1)
        self.opened = self.proc.stdout.readline().strip()

    def cmd(self, line: str) -> str:
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        out = self.proc.stdout.readline().strip()
        assert out, f"probe died: {self.proc.stderr.read()}"
        return out

    def send(self, can_id: int, flags: int, data: bytes, length: int | None = None) -> int:
        extra = f" {length}" if length is not None else ""
        out = self.cmd(f"send {can_id:x} {flags} {data.hex() or '-'}{extra}")
        assert out.startswith("sent "), out
        return int(out.split()[1])

    def recv(self, timeout_us: int):
        """(id, flags, len, data) | None on timeout | negative errno."""
        out = self.cmd(f"recv {timeout_us}")
        if out == "timeout":
            return None
        if out.startswith("error "):
            return int(out.split()[1])
        _, cid, flags, length, data = out.split()
        return int(cid, 16), int(flags), int(length), b"" if data == "-" else bytes.fromhex(data)

    def close(self):
        if self.proc.poll() is None:
            try:
                self.proc.stdin.write("quit\n")
                self.proc.stdin.flush()
            except BrokenPipeError:
                pass
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        for f in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
            f.close()
