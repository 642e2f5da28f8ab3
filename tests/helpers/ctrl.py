"""One fw_ctrl_t from Python: the ctypes face of the controller
(build/libctrl_testhook.so, fuzz/ctrl_testhook.c, over build/libfwcore.so)
with the default configuration (configs/), and frames laid out as the DBC
says. Every id, length, node mask and value-table number here is read from
the DBC (armproto), never written down again."""

from __future__ import annotations

import ctypes
import struct
from dataclasses import dataclass

from armproto.dbc import NODE_MASK, codes, db
from armproto.ticks import TICK_MOD

from . import built

FLAG_EXTENDED, FLAG_REMOTE, FLAG_FD, FLAG_ERROR = 0x01, 0x02, 0x04, 0x08


def _base(name: str) -> int:
    return db().get_message_by_name(name).frame_id


def _length(name: str) -> int:
    return db().get_message_by_name(name).length


#: fw_ctrl_counters_t's rejection causes, as FW_COUNTERS names them
CAUSES = ("bad_length", "unknown_id", "bad_format", "bad_value", "wrong_state", "bad_sequence")

# dbc/arm.dbc: base ids (arbitration id = base | node) and lengths
ESTOP, ENCODER, TORQUE, JOINT_TARGET, CART_GOAL, COMMAND = (
    _base(n) for n in ("ESTOP", "ENCODER_FEEDBACK", "TORQUE_SETPOINT", "JOINT_TARGET",
                       "CART_GOAL", "COMMAND"))
PARAM_SET, PARAM_GET, GOAL_STATUS, PARAM_ACK, SETPOINT_TRACE = (
    _base(n) for n in ("PARAM_SET", "PARAM_GET", "GOAL_STATUS", "PARAM_ACK", "SETPOINT_TRACE"))
COMMAND_ACK, FW_STATUS, FW_COUNTERS, PLANT_EE, PLANT_STATUS = (
    _base(n) for n in ("COMMAND_ACK", "FW_STATUS", "FW_COUNTERS", "PLANT_EE", "PLANT_STATUS"))
_RX = {ESTOP: "ESTOP", ENCODER: "ENCODER_FEEDBACK", JOINT_TARGET: "JOINT_TARGET",
       CART_GOAL: "CART_GOAL", COMMAND: "COMMAND", PARAM_SET: "PARAM_SET", PARAM_GET: "PARAM_GET"}
_TX = {TORQUE: "TORQUE_SETPOINT", GOAL_STATUS: "GOAL_STATUS", PARAM_ACK: "PARAM_ACK",
       SETPOINT_TRACE: "SETPOINT_TRACE", COMMAND_ACK: "COMMAND_ACK", FW_STATUS: "FW_STATUS",
       FW_COUNTERS: "FW_COUNTERS"}
RX_LENGTH = {b: _length(n) for b, n in _RX.items()}
TX_LENGTH = {b: _length(n) for b, n in _TX.items()}
IGNORED_BASES = set(TX_LENGTH) | {PLANT_EE, PLANT_STATUS}   # sent by us, or telemetry for the host

_STATE = codes("FW_STATUS", "FS_STATE")
BOOT, IDLE, ENABLED, FAULT, ESTOPPED = (_STATE[k] for k in ("boot", "idle", "enabled", "fault",
                                                            "estop"))
_CMD = codes("COMMAND", "CMD_CODE")
CMD_ENABLE, CMD_DISABLE, CMD_CLEAR_FAULT = _CMD["enable"], _CMD["disable"], _CMD["clear_fault"]
_GS = codes("GOAL_STATUS", "GS_STATUS")
GOAL_ACCEPTED, GOAL_REJECTED, GOAL_REACHED = _GS["accepted"], _GS["rejected"], _GS["reached"]
REASON = codes("GOAL_STATUS", "GS_REASON")
FAULTS = codes("FW_STATUS", "FS_FAULT")


@dataclass(frozen=True)
class Frame:
    id: int
    flags: int
    data: bytes          # len(data) is the frame's length

    @property
    def base(self) -> int:
        return self.id & ~NODE_MASK


def load_testhook() -> ctypes.CDLL:
    """The helper `make test` built; it links build/libfwcore.so, the core
    the other Python tests load."""
    fwcore = built("libfwcore.so")
    hook = built("libctrl_testhook.so")
    ctypes.CDLL(str(fwcore))                 # the exact file the helper's rpath finds
    lib = ctypes.CDLL(str(hook))
    vp, u8p = ctypes.c_void_p, ctypes.c_char_p
    lib.ctrl_cfg_sizeof.restype = lib.ctrl_sizeof.restype = lib.ctrl_rec_size.restype = \
        ctypes.c_size_t
    lib.ctrl_make_default.argtypes = [vp, vp, ctypes.c_int, ctypes.c_uint]
    lib.ctrl_on_frame.argtypes = [vp, vp, ctypes.c_uint32, ctypes.c_uint, ctypes.c_uint, u8p,
                                  vp, ctypes.c_size_t]
    lib.ctrl_tick.argtypes = [vp, vp, vp, ctypes.c_size_t]
    for fn in ("ctrl_state", "ctrl_fault", "ctrl_goal_active"):
        getattr(lib, fn).argtypes = [vp]
    for fn in ("ctrl_counters", "ctrl_causes", "ctrl_set_point", "ctrl_measured", "ctrl_torque"):
        getattr(lib, fn).argtypes = [vp, vp]
    lib.ctrl_cfg_set.argtypes = [vp, vp, ctypes.c_char_p, ctypes.c_uint, ctypes.c_int64]
    lib.ctrl_on_frame_prefilled.argtypes = [vp, vp, ctypes.c_uint32, ctypes.c_uint, u8p,
                                            ctypes.c_uint]
    for fn in ("ctrl_report_send_error", "ctrl_report_deadline_miss"):
        getattr(lib, fn).argtypes = [vp]
    for fn in ("ctrl_control_bytes", "ctrl_params_bytes"):
        getattr(lib, fn).argtypes = [vp, vp, ctypes.c_size_t]
        getattr(lib, fn).restype = ctypes.c_size_t
    return lib


class Ctrl:
    """One fw_ctrl_t on the default configuration (fw_ctrl_cfg_default(): configs/)."""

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

    def counters(self) -> tuple[int, ...]:
        """frames_rx, frames_rejected, encoder_lost, deadline_misses,
        outbox_overflow, send_errors"""
        a = (ctypes.c_uint32 * 6)()
        self.lib.ctrl_counters(self.c, a)
        return tuple(a)

    def causes(self) -> dict[str, int]:
        """The rejection counters by cause (their sum is frames_rejected)."""
        a = (ctypes.c_uint32 * len(CAUSES))()
        self.lib.ctrl_causes(self.c, a)
        return dict(zip(CAUSES, a))

    def configure(self, field: str, value: float | tuple[float, ...]) -> None:
        """Sets a configuration field (fw/ctrl_cfg.h name, SI units; one value
        per element) and restarts the controller on it (state BOOT)."""
        values = value if isinstance(value, tuple) else (value,)
        for elem, v in enumerate(values):
            rc = self.lib.ctrl_cfg_set(self.cfg, self.c, field.encode(), elem, round(v * 1e9))
            assert rc == 0, f"configuration {field}[{elem}] = {v} refused ({rc})"

    def frame_prefilled(self, base: int, data: bytes, prefill: int) -> int:
        """Hands in a frame with an outbox already holding `prefill` frames;
        the outbox count afterwards."""
        return self.lib.ctrl_on_frame_prefilled(self.cfg, self.c, base | self.node, len(data),
                                                data, prefill)

    def report_send_error(self) -> None:
        self.lib.ctrl_report_send_error(self.c)

    def report_deadline_miss(self) -> None:
        self.lib.ctrl_report_deadline_miss(self.c)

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

    # -- well-formed frames (the DBC's layouts, encoded by cantools) --
    def encoder(self, tick: int, q16=(0, 39322, -78643)) -> list[Frame]:
        """ENCODER_FEEDBACK: the tick (wrapped), three raw Q16 angles."""
        return self.frame(ENCODER, raw("ENCODER_FEEDBACK", ENC_TICK=tick % TICK_MOD,
                                       ENC_Q0=q16[0], ENC_Q1=q16[1], ENC_Q2=q16[2]))

    def command(self, code: int, seq: int = 0) -> list[Frame]:
        return self.frame(COMMAND, raw("COMMAND", CMD_CODE=code, CMD_SEQ=seq))

    def estop(self, node: int | None = None) -> list[Frame]:
        return self.frame(ESTOP, raw("ESTOP", ESTOP_REQUEST=1), node=node)

    def goal(self, xyz, goal_id: int, **kw) -> list[Frame]:
        return self.frame(CART_GOAL, cart_goal(*xyz, goal_id=goal_id, **kw))


def raw(message: str, **signals) -> bytes:
    """A frame's payload from raw (unscaled) signal values."""
    return db().get_message_by_name(message).encode(signals, scaling=False, strict=True)


def decoded(f: Frame) -> dict:
    """A frame's raw signal values (its message from its base id)."""
    m = db().get_message_by_frame_id(f.base)
    return m.decode(f.data, decode_choices=False, scaling=False)


def torque_of(f: Frame) -> tuple[int, int, tuple[int, int, int]]:
    """(tick, brake, (tau0, tau1, tau2) in 0.1 N*m) of a TORQUE_SETPOINT."""
    d = decoded(f)
    return d["TQ_TICK"], d["TQ_BRAKE"], (d["TQ_TAU0"], d["TQ_TAU1"], d["TQ_TAU2"])


def goal_status_of(f: Frame) -> tuple[int, int, int]:
    """(goal id, status, reason) of a GOAL_STATUS."""
    d = decoded(f)
    return d["GS_GOAL_ID"], d["GS_STATUS"], d["GS_REASON"]


def cart_goal(x_m: float, y_m: float, z_m: float, goal_id: int, branch: int = 0,
              line: bool = False, move_time_s: float = 0.0) -> bytes:
    """CART_GOAL's payload, the coordinates rounded to the wire's resolution."""
    return db().get_message_by_name("CART_GOAL").encode(
        {"GOAL_X": x_m, "GOAL_Y": y_m, "GOAL_Z": z_m, "GOAL_ID": goal_id, "GOAL_BRANCH": branch,
         "GOAL_LINE": int(line), "GOAL_MOVE_TIME": move_time_s}, scaling=True, strict=True)
