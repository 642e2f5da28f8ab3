"""Helpers for the bad-input tests (issue 5 item 5): the ctypes face of
fw_ctrl (build/libctrl_testhook.so, fuzz/ctrl_testhook.c) and the DBC's ids.
A plain module, not conftest.py: `conftest` is not importable by name when
several test directories have one."""

from __future__ import annotations

import ctypes
import struct
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BUILD = ROOT / "build"
FWCORE = BUILD / "libfwcore.so"
TESTHOOK = BUILD / "libctrl_testhook.so"

FLAG_EXTENDED, FLAG_REMOTE, FLAG_FD, FLAG_ERROR = 0x01, 0x02, 0x04, 0x08
NODE_MASK = 0x0F

# dbc/arm.dbc: base ids (arbitration id = base | node) and lengths
ESTOP, ENCODER, TORQUE, JOINT_TARGET, CART_GOAL, COMMAND = 0x00, 0x10, 0x20, 0x30, 0x40, 0x50
PARAM_SET, PARAM_GET, GOAL_STATUS, PARAM_ACK, SETPOINT_TRACE = 0x60, 0x70, 0x80, 0x90, 0xA0
COMMAND_ACK, FW_STATUS, FW_COUNTERS, PLANT_EE, PLANT_STATUS = 0xB0, 0xC0, 0xD0, 0xE0, 0xF0
RX_LENGTH = {ESTOP: 1, ENCODER: 8, JOINT_TARGET: 8, CART_GOAL: 8, COMMAND: 2, PARAM_SET: 8,
             PARAM_GET: 3}
TX_LENGTH = {TORQUE: 8, GOAL_STATUS: 8, PARAM_ACK: 8, SETPOINT_TRACE: 8, COMMAND_ACK: 3,
             FW_STATUS: 8, FW_COUNTERS: 8}
IGNORED_BASES = set(TX_LENGTH) | {PLANT_EE, PLANT_STATUS}   # sent by us, or telemetry for the host

# fw/ctrl.h
BOOT, IDLE, ENABLED, FAULT, ESTOPPED = range(5)
CMD_ENABLE, CMD_DISABLE, CMD_CLEAR_FAULT = 1, 2, 3
GOAL_ACCEPTED, GOAL_REJECTED = 1, 2


@dataclass(frozen=True)
class Frame:
    id: int
    flags: int
    data: bytes          # len(data) is the frame's length

    @property
    def base(self) -> int:
        return self.id & ~NODE_MASK


def build_testhook() -> ctypes.CDLL:
    """Builds (cheap when up to date) and loads the helper; it links
    build/libfwcore.so, the core the other Python tests load."""
    r = subprocess.run(["make", "-s", "ctrl-testhook"], cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        pytest.fail(f"make ctrl-testhook failed:\n{r.stdout}{r.stderr}")
    ctypes.CDLL(str(FWCORE))                 # the exact file the helper's rpath finds
    lib = ctypes.CDLL(str(TESTHOOK))
    vp, u8p = ctypes.c_void_p, ctypes.c_char_p
    lib.ctrl_cfg_sizeof.restype = lib.ctrl_sizeof.restype = lib.ctrl_rec_size.restype = \
        ctypes.c_size_t
    lib.ctrl_make_default.argtypes = [vp, vp, ctypes.c_int, ctypes.c_uint]
    lib.ctrl_on_frame.argtypes = [vp, vp, ctypes.c_uint32, ctypes.c_uint, ctypes.c_uint, u8p,
                                  vp, ctypes.c_size_t]
    lib.ctrl_tick.argtypes = [vp, vp, vp, ctypes.c_size_t]
    for fn in ("ctrl_state", "ctrl_fault", "ctrl_goal_active"):
        getattr(lib, fn).argtypes = [vp]
    for fn in ("ctrl_counters", "ctrl_set_point", "ctrl_measured", "ctrl_torque"):
        getattr(lib, fn).argtypes = [vp, vp]
    for fn in ("ctrl_control_bytes", "ctrl_params_bytes"):
        getattr(lib, fn).argtypes = [vp, vp, ctypes.c_size_t]
        getattr(lib, fn).restype = ctypes.c_size_t
    return lib


class Ctrl:
    """One fw_ctrl_t with armfw's default configuration (fuzz/fz_ctrl_cfg.h)."""

    def __init__(self, lib: ctypes.CDLL, lockstep: bool = False, node: int = 1):
        self.lib, self.node, self.lockstep = lib, node, lockstep
        self.cfg = ctypes.create_string_buffer(lib.ctrl_cfg_sizeof())
        self.c = ctypes.create_string_buffer(lib.ctrl_sizeof())
        self.rec = lib.ctrl_rec_size()
        self.out = ctypes.create_string_buffer(self.rec * lib.ctrl_outbox_max())
        lib.ctrl_make_default(self.cfg, self.c, int(lockstep), node)

    def _frames(self, n: int) -> list[Frame]:
        assert n >= 0, "outbox overflow"
        raw = self.out.raw
        frames = []
        for k in range(n):
            r = raw[k * self.rec:(k + 1) * self.rec]
            can_id, length, flags = struct.unpack_from("<IBB", r)
            frames.append(Frame(can_id, flags, bytes(r[6:6 + length])))
        return frames

    def send(self, f: Frame) -> list[Frame]:
        n = self.lib.ctrl_on_frame(self.cfg, self.c, f.id, f.flags, len(f.data), f.data,
                                   self.out, len(self.out))
        return self._frames(n)

    def frame(self, base: int, data: bytes, flags: int = 0, node: int | None = None) -> list[Frame]:
        return self.send(Frame(base | (self.node if node is None else node), flags, data))

    def tick(self) -> list[Frame]:
        return self._frames(self.lib.ctrl_tick(self.cfg, self.c, self.out, len(self.out)))

    @property
    def state(self) -> int:
        return self.lib.ctrl_state(self.c)

    def counters(self) -> tuple[int, int, int, int]:
        """frames_rx, frames_rejected, encoder_lost, deadline_misses"""
        a = (ctypes.c_uint32 * 4)()
        self.lib.ctrl_counters(self.c, a)
        return tuple(a)

    def set_point(self) -> tuple[int, int, int]:
        a = (ctypes.c_int32 * 3)()
        self.lib.ctrl_set_point(self.c, a)
        return tuple(a)

    def control_bytes(self) -> bytes:
        n = self.lib.ctrl_control_bytes(self.c, None, 0)
        b = ctypes.create_string_buffer(n)
        self.lib.ctrl_control_bytes(self.c, b, n)
        return b.raw

    def params_bytes(self) -> bytes:
        n = self.lib.ctrl_params_bytes(self.c, None, 0)
        b = ctypes.create_string_buffer(n)
        self.lib.ctrl_params_bytes(self.c, b, n)
        return b.raw

    # -- well-formed frames (the DBC's layouts) --
    def encoder(self, tick: int, q16=(0, 39322, -78643)) -> list[Frame]:
        """ENCODER_FEEDBACK: 7-bit tick, three 19-bit signed Q16 angles."""
        v = tick & 0x7F
        for k, q in enumerate(q16):
            v |= (q & 0x7FFFF) << (7 + 19 * k)
        return self.frame(ENCODER, v.to_bytes(8, "little"))

    def command(self, code: int, seq: int = 0) -> list[Frame]:
        return self.frame(COMMAND, bytes([code, seq]))

    def estop(self, node: int | None = None) -> list[Frame]:
        return self.frame(ESTOP, b"\x01", node=node)


def torque_of(f: Frame) -> tuple[int, int, tuple[int, int, int]]:
    """(tick, brake, (tau0, tau1, tau2) in 0.1 N*m) of a TORQUE_SETPOINT."""
    v = int.from_bytes(f.data, "little")

    def s16(x: int) -> int:
        return x - 0x10000 if x & 0x8000 else x
    return v & 0x7F, (v >> 7) & 1, tuple(s16((v >> (8 + 16 * k)) & 0xFFFF) for k in range(3))


def goal_status_of(f: Frame) -> tuple[int, int, int]:
    """(goal id, status, reason) of a GOAL_STATUS."""
    return f.data[0], f.data[1], f.data[2]


def cart_goal(x_m: float, y_m: float, z_m: float, goal_id: int, branch: int = 0,
              line: bool = False, move_time_s: float = 0.0) -> bytes:
    def s16(v: float) -> int:
        return round(v * 10000) & 0xFFFF
    v = s16(x_m) | s16(y_m) << 16 | s16(z_m) << 32 | (goal_id & 0xFF) << 48
    v |= (branch & 3) << 56 | int(line) << 58 | (round(move_time_s / 0.2) & 31) << 59
    return v.to_bytes(8, "little")
