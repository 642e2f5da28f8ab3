"""The plant's four frames as (arbitration id, payload), for one node.

`PlantCodec(node)` packs ENCODER_FEEDBACK, PLANT_EE and PLANT_STATUS and reads
TORQUE_SETPOINT with armproto.codec's precomputed codecs, which equal
cantools' bytes and values (tests/protocol/test_codec.py). Values are
clamped into the DBC's ranges before they are packed, so a joint beyond
+-4 rad (impossible inside the URDF's limits) or a NaN cannot crash the loop,
and cantools' per-signal range check is not needed.
"""

from __future__ import annotations

from armproto import codec as fastcodec
from armproto import dbc as protocol

Q_MIN_RAD = protocol.signal("ENCODER_FEEDBACK", "ENC_Q0").minimum
Q_MAX_RAD = protocol.signal("ENCODER_FEEDBACK", "ENC_Q0").maximum
EE_MIN_M = protocol.signal("PLANT_EE", "EE_X").minimum
EE_MAX_M = protocol.signal("PLANT_EE", "EE_X").maximum
EE_SEQ_MOD = 1 << protocol.signal("PLANT_EE", "EE_SEQ").length


def clamp(x, lo: float, hi: float) -> float:
    x = float(x)
    if not x == x:          # NaN: cannot happen from PyBullet; encode as 0, never crash
        return 0.0
    return lo if x < lo else hi if x > hi else x


def _codec(name: str):
    c = fastcodec.for_message(name)
    if c is None:
        raise RuntimeError(f"armproto.codec has no precomputed codec for {name}")
    return c


class PlantCodec:
    """Frames of one node's plant: what it sends, and the torque it reads."""

    def __init__(self, node: int) -> None:
        self.node = node
        self._enc = _codec("ENCODER_FEEDBACK").pack
        self._ee = _codec("PLANT_EE").pack
        self._st = _codec("PLANT_STATUS").encode
        self._tq_decode = _codec("TORQUE_SETPOINT").decode
        self._tq_unpack = _codec("TORQUE_SETPOINT").unpack
        self.tq_len = protocol.db().get_message_by_name("TORQUE_SETPOINT").length
        self.modes = protocol.codes("PLANT_STATUS", "PL_MODE")
        self.enc_id = protocol.frame_id("ENCODER_FEEDBACK", node)
        self.ee_id = protocol.frame_id("PLANT_EE", node)
        self.st_id = protocol.frame_id("PLANT_STATUS", node)
        self.tq_id = protocol.frame_id("TORQUE_SETPOINT", node)

    def encoder(self, tick: int, q) -> tuple[int, bytes]:
        lo, hi = Q_MIN_RAD, Q_MAX_RAD
        q0, q1, q2 = q
        # a float within range as it is (NaN fails the test and is clamped to 0)
        return self.enc_id, self._enc(tick, q0 if lo <= q0 <= hi else clamp(q0, lo, hi),
                                      q1 if lo <= q1 <= hi else clamp(q1, lo, hi),
                                      q2 if lo <= q2 <= hi else clamp(q2, lo, hi))

    def ee(self, seq: int, xyz) -> tuple[int, bytes]:
        return self.ee_id, self._ee(clamp(xyz[0], EE_MIN_M, EE_MAX_M), clamp(xyz[1], EE_MIN_M, EE_MAX_M),
                                    clamp(xyz[2], EE_MIN_M, EE_MAX_M), seq)

    def status(self, mode: str, rtf: float, late: int, slips: int, age_max: int,
               resends: int) -> tuple[int, bytes]:
        return self.st_id, self._st({"PL_MODE": self.modes[mode], "PL_RTF": clamp(rtf, 0.0, 65.535),
                                     "PL_LATE": late % 65536, "PL_SLIPS": slips % 256,
                                     "PL_TORQUE_AGE_MAX": min(age_max, 255),
                                     "PL_RESENDS": resends % 256})

    def torque(self, frame: tuple) -> dict | None:
        """Signals of a TORQUE_SETPOINT for our node, or None for any other
        frame (arbitration id, not a plain standard data frame, payload)."""
        fid, odd, data = frame
        if fid != self.tq_id or odd or len(data) != self.tq_len:
            return None
        return self._tq_decode(data)

    def torque_tuple(self, frame: tuple) -> tuple | None:
        """torque() as (TQ_TICK, TQ_BRAKE, TQ_TAU0, TQ_TAU1, TQ_TAU2), the signal
        order (the lockstep loop's form: no dict a tick)."""
        fid, odd, data = frame
        if fid != self.tq_id or odd or len(data) != self.tq_len:
            return None
        return self._tq_unpack(data)
