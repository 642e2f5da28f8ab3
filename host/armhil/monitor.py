"""What `armctl monitor` shows: the latest state of one node, from its frames.

Only the newest frame of each message is kept and decoded when the view is
drawn (a lockstep bus carries tens of thousands of frames a second; decoding
each would fall behind); every frame is counted, for the rates.
"""

from __future__ import annotations

import time

import can

from armproto.dbc import NODE_MASK, db, name_of

from .client import COUNTER_NAMES, goal_event


class MonitorState:
    def __init__(self, node: int):
        self.node = node
        self.latest: dict[str, can.Message] = {}
        self.counters: dict[int, can.Message] = {}      # FW_COUNTERS page -> frame
        self.count: dict[str, int] = {}
        self._rate_mark = (time.monotonic(), 0)
        self.encoder_hz = 0.0
        self.names = {m.frame_id: m.name for m in db().messages}

    def feed(self, msg: can.Message):
        if msg.is_extended_id or msg.is_error_frame or msg.arbitration_id & NODE_MASK != self.node:
            return
        name = self.names.get(msg.arbitration_id & ~NODE_MASK)
        if name is None:
            return
        self.count[name] = self.count.get(name, 0) + 1
        if name == "FW_COUNTERS" and msg.data:
            self.counters[msg.data[0]] = msg
        else:
            self.latest[name] = msg

    def _sig(self, name: str) -> dict | None:
        m = self.latest.get(name)
        if m is None:
            return None
        try:
            return db().get_message_by_name(name).decode(bytes(m.data), decode_choices=False)
        except Exception:       # a malformed frame of ours: show nothing rather than stop
            return None

    def _rate(self):
        now, n = time.monotonic(), self.count.get("ENCODER_FEEDBACK", 0)
        t0, n0 = self._rate_mark
        if now - t0 >= 0.5:
            self.encoder_hz = (n - n0) / (now - t0)
            self._rate_mark = (now, n)

    def lines(self) -> list[str]:
        """The full view, one string per line."""
        self._rate()
        out = []
        st = self._sig("FW_STATUS")
        if st is None:
            out.append(f"node {self.node}: no heartbeat (FW_STATUS) yet")
        else:
            out.append(f"node {self.node}: {name_of('FW_STATUS', 'FS_STATE', st['FS_STATE'])} "
                       f"({name_of('FW_STATUS', 'FS_MODE', st['FS_MODE']).lower()}), "
                       f"fault {name_of('FW_STATUS', 'FS_FAULT', st['FS_FAULT'])}")
        c = {}
        for m in self.counters.values():
            try:
                sig = db().get_message_by_name("FW_COUNTERS").decode(bytes(m.data), decode_choices=False)
            except Exception:
                continue
            c.update({COUNTER_NAMES[k]: int(v) for k, v in sig.items() if k in COUNTER_NAMES})
        if c:
            order = [k for k in COUNTER_NAMES.values() if k in c]
            out.append("counters: " + ", ".join(f"{k} {c[k]}" for k in order))
        elif st is not None:
            out.append(f"counters: frames_rx {st['FS_FRAMES_RX']}, rejected {st['FS_FRAMES_REJECTED']}, "
                       f"encoder_lost {st['FS_ENCODER_LOST']}, deadline_misses {st['FS_DEADLINE_MISSES']}")
        enc, sp, tq = self._sig("ENCODER_FEEDBACK"), self._sig("SETPOINT_TRACE"), self._sig("TORQUE_SETPOINT")
        out.append(f"encoder {self.encoder_hz:7.0f} frames/s" + (
            f", brake {'on' if tq['TQ_BRAKE'] else 'off'}" if tq else ""))
        for j in range(3):
            q = f"{enc[f'ENC_Q{j}']:+8.4f}" if enc else "       -"
            s = f"{sp[f'SP_Q{j}']:+8.4f}" if sp else "       -"
            t = f"{tq[f'TQ_TAU{j}']:+9.1f}" if tq else "        -"
            out.append(f"  joint {j}: measured {q} rad  set point {s} rad  torque {t} N·m")
        ee = self._sig("PLANT_EE")
        if ee:
            out.append(f"  end effector ({ee['EE_X']:+.4f}, {ee['EE_Y']:+.4f}, {ee['EE_Z']:+.4f}) m")
        gs = self._sig("GOAL_STATUS")
        if gs:
            ev = goal_event(gs)
            text = f"goal {ev.goal_id}: {ev.status}"
            if ev.reason:
                text += f" ({ev.reason})"
            if ev.error_mm is not None:
                text += f", {ev.error_words()} (firmware) after {ev.elapsed_words()}"
            out.append(text)
        else:
            out.append("goal: none seen")
        return out

    def line(self) -> str:
        """The view on one line (stdout is not a terminal)."""
        return " | ".join(line.strip() for line in self.lines())
