"""The firmware in the rig's own process: `Rig(bus="inproc")`.

The same frames as on the rig's private bus, handed between the plant and
the firmware by function call instead of through the kernel: the firmware
is build/libarmfw_inproc.so (firmware/port/inproc/inproc.h), armfw's
lockstep loop without its link, built from the same tree as build/armfw
(the same core, command line, option table and receive filter). Every frame
the plant and the rig send goes in, in sending order, and what the firmware
answers comes back in its sending order, exactly as the bus delivers them
to and from armfw, so a run records the same can.log byte for byte
(tests/rig/test_inproc.py compares them on the scenario files).

Why: a lockstep tick over the bus is two datagrams, two wake-ups and four
system calls; on a shared VM that is more than the physics (make bench: rtt
against plant_only). A rig is the only user of its bus, so sweeps, tuning
trials and scenario runs need none of it. `make run`, the stack and
everything a host watches stay on the bus.

Only for a Linux build with the library beside it (FIRMWARE's directory
holds libarmfw_inproc.so: `make` builds both); the Cortex-M4 image runs on
the bus.
"""

from __future__ import annotations

import ctypes
import time
from collections import deque
from pathlib import Path

LIB_NAME = "libarmfw_inproc.so"
RECORD = 14
MAX_OUT = 12


class InprocError(Exception):
    """The in-process firmware cannot run (why, in one line)."""


def library_for(firmware_path: str | Path) -> Path:
    """The in-process library built with this firmware (beside it)."""
    return Path(firmware_path).resolve().parent / LIB_NAME


def unavailable(firmware=None) -> str | None:
    """Why a rig on this firmware cannot run in process, or None."""
    from armhil.launch import Firmware

    try:
        fw = firmware if isinstance(firmware, Firmware) else Firmware.at(firmware)
    except Exception as e:
        return str(e)
    if fw.kind != "linux":
        return f"{fw.words()}: only a Linux build runs in process"
    lib = library_for(fw.path)
    if not lib.exists():
        return f"{lib} is missing (make builds it beside {fw.path.name})"
    return None


class InprocFirmware:
    """One firmware core in this process, configured by armfw's argv."""

    def __init__(self, argv: list[str], log_path: Path):
        lib_path = library_for(argv[0])
        self.lib = ctypes.CDLL(str(lib_path))
        self.lib.armfw_inproc_open.restype = ctypes.c_void_p
        self.lib.armfw_inproc_open.argtypes = [ctypes.c_int, ctypes.POINTER(ctypes.c_char_p),
                                               ctypes.POINTER(ctypes.c_int)]
        self.lib.armfw_inproc_frame.restype = ctypes.c_int
        self.lib.armfw_inproc_frame.argtypes = [ctypes.c_void_p, ctypes.c_uint32, ctypes.c_uint8,
                                                ctypes.c_char_p, ctypes.c_uint8, ctypes.c_char_p]
        self.lib.armfw_inproc_close.argtypes = [ctypes.c_void_p]
        self.lib.armfw_inproc_steps.restype = ctypes.c_uint32
        self.lib.armfw_inproc_steps.argtypes = [ctypes.c_void_p]
        words = [str(a).encode() for a in argv]
        arr = (ctypes.c_char_p * len(words))(*words)
        rc = ctypes.c_int(0)
        self.log_path = Path(log_path)
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        self.log_path.write_text("in process (" + str(lib_path) + "): " + " ".join(map(str, argv)) + "\n")
        self.h = self.lib.armfw_inproc_open(len(words), arr, ctypes.byref(rc))
        if not self.h:
            raise InprocError(f"the firmware refused its command line (exit {rc.value}; "
                              "its reasons are on stderr)")
        self._out = ctypes.create_string_buffer(RECORD * MAX_OUT)
        self._frame = self.lib.armfw_inproc_frame

    def frame(self, fid: int, data: bytes, flags: int = 0) -> list[tuple[int, bytes]]:
        """One frame in; the frames the firmware sends for it, in order."""
        n = self._frame(self.h, fid, flags, bytes(data), len(data), self._out)
        if n <= 0:
            return []
        raw = self._out.raw
        return [(int.from_bytes(raw[o:o + 4], "little"), raw[o + 4], raw[o + 6:o + 6 + raw[o + 5]])
                for o in range(0, n * RECORD, RECORD)]

    @property
    def steps(self) -> int:
        return int(self.lib.armfw_inproc_steps(self.h))

    def close(self) -> None:
        if self.h:
            self.lib.armfw_inproc_close(self.h)
            self.h = None


class InprocPort:
    """The plant's port (sim_bridge.ports) on an in-process firmware: send()
    hands the frame in, recv() returns what it sent back, oldest first.
    Nothing arrives on its own: an empty queue stays empty, so recv() waits
    its timeout (as a bus would) and returns None."""

    def __init__(self, firmware: InprocFirmware):
        self.fw = firmware
        self.queue: deque = deque()
        self.undecodable = 0

    def send(self, fid: int, data: bytes) -> None:
        for oid, flags, odata in self.fw.frame(fid, data):
            self.queue.append((oid, bool(flags), odata))

    def recv(self, timeout_s: float):
        if self.queue:
            return self.queue.popleft()
        if timeout_s > 0:
            time.sleep(timeout_s)
        return None

    def close(self) -> None:
        pass


class InprocChild:
    """What the rig holds in place of a firmware process (armhil.launch.Child's
    face: it never dies on its own)."""

    name = "firmware"

    def __init__(self, firmware: InprocFirmware):
        self.fw = firmware
        self.log_path = firmware.log_path
        self.pid = None

    def alive(self) -> bool:
        return self.fw.h is not None

    def check(self) -> None:
        pass

    def poll(self):             # armhil.launch.stop() treats it as a finished process
        return 0

    def wait(self, timeout=None):
        return 0

    def report(self) -> str:
        return "firmware (in process)"
