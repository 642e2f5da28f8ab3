"""Gains changed over CAN while the arm moves (on the rig: the new gain lands
at a tick of the test's choosing), and bad gain frames (on a Stack: RTR and
extended frames, which the rig does not send, are among them)."""

from __future__ import annotations

import can
import numpy as np
import pytest

from armhil.client import get_param, read_status
from armproto.dbc import decode, encode, frame_id
from helpers.bus import ANSWER_S

pytestmark = pytest.mark.stack


def param_frame(node, joint, param, value_q16, seq):
    return encode("PARAM_SET", node, PS_SEQ=seq, PS_JOINT=joint, PS_PARAM=param,
                  PS_VALUE=value_q16 / 65536)


def by_tick(rig, name: str) -> dict[int, float]:
    """{tick: value} of one signal of the firmware's or the plant's frames."""
    ticks, values = rig.run_data.signal(name)
    return dict(zip(ticks.tolist(), values.tolist()))


@pytest.mark.parametrize("gain,old,new", [("i", 2000.0, 8000.0), ("p", 6000.0, 20000.0)])
def test_gain_change_mid_move_has_no_bump_beyond_its_own_effect(rig, gain, old, new):
    rig.enable()
    assert rig.set_param(gain, old, joint=1).result == "ok"
    # a 50 Hz derivative filter takes the encoder-quantisation jitter out of the
    # torque, so that a jump of a few N*m is measurable
    assert rig.set_param("d_filter_hz", 50, joint=1).result == "ok"
    k0 = rig.tick
    q_now = [0.0, 0.6, -1.2]
    rig.joint_target([q_now[0], q_now[1] + 0.8, q_now[2]], "move")
    rig.run(ticks=400)                                  # mid-move
    ack = rig.set_param(gain, new, joint=1)             # sent now, applied before the next step
    assert ack.result == "ok"
    ks = k0 + 400 + 1                                   # first torque computed with the new gain
    rig.run(until=lambda r: r.tick >= k0 + 900, max_ticks=900)
    q, sp, tau = by_tick(rig, "ENC_Q1"), by_tick(rig, "SP_Q1"), by_tick(rig, "TQ_TAU1")
    # Compare straight-line fits on either side of the switch (30 ticks
    # before, 8 after: the response to the new gain bends the torque soon),
    # evaluated at the switching tick.
    before = [k for k in range(ks - 30, ks) if k in tau]
    after = [k for k in range(ks, ks + 8) if k in tau]
    fit_b = np.polyfit(before, [tau[k] for k in before], 1)
    fit_a = np.polyfit(after, [tau[k] for k in after], 1)
    jump = np.polyval(fit_a, ks) - np.polyval(fit_b, ks)
    # error at the switching tick: set point traced every 2nd tick, interpolated
    s = sp.get(ks, (sp.get(ks - 1, np.nan) + sp.get(ks + 1, np.nan)) / 2)
    err = s - q[ks]
    own = (new - old) * err if gain == "p" else (new - old) * err / 1000.0
    noise = np.std([tau[k] - np.polyval(fit_b, k) for k in before])
    print(f"{gain}: {old} -> {new} at tick {ks}: jump {jump:.3f} N*m, own effect {own:.3f}, "
          f"residual noise {noise:.2f}")
    assert abs(jump - own) <= 2 * noise + 1.0 + 0.15 * abs(own)
    if gain == "p":
        assert abs(own) > 5 and jump * own > 0   # the jump is there and measurable
    assert rig.get_param(gain, joint=1).value == pytest.approx(new)


def test_bad_gain_frames_are_rejected_and_leave_the_gains_alone(lockstep_stack):
    stack, bus = lockstep_stack
    node = stack.node

    def gains():
        return {(j, g): get_param(bus, node, j, g, timeout_s=ANSWER_S)["value"]
                for j in range(3) for g in ("p", "i", "d", "i_clamp")}

    before = gains()
    rejected_before = read_status(bus, node, ANSWER_S)["frames_rejected"]
    cases = [
        ((1, 0, 40000.0), "out_of_range"),   # p above the 30000 ceiling
        ((1, 3, 5000.0), "out_of_range"),    # i_clamp above the effort limit
        ((7, 0, 100.0), "bad_joint"),
        ((1, 42, 1.0), "unknown_param"),
        ((0, 6, 0.5), "out_of_range"),       # a flag must be 0 or 1
    ]
    for seq, ((joint, param, value), want) in enumerate(cases):
        bus.send(param_frame(node, joint, param, round(value * 65536), 200 + seq))
        ack = None
        for _ in range(2000):
            rx = bus.recv(timeout=1.0)
            d = decode(rx, node) if rx else None
            if d and d[0] == "PARAM_ACK" and int(d[1]["PA_SEQ"]) == 200 + seq:
                ack = d[1]
                break
        assert ack is not None
        assert {1: "out_of_range", 2: "unknown_param", 3: "bad_joint"}[int(ack["PA_RESULT"])] == want
    # malformed frames on the PARAM_SET id: wrong length, RTR, extended id
    pid = frame_id("PARAM_SET", node)
    for msg in (can.Message(arbitration_id=pid, data=b"\x01\x01\x00\x00\x00", is_extended_id=False),
                can.Message(arbitration_id=pid, is_remote_frame=True, dlc=8, is_extended_id=False),
                can.Message(arbitration_id=pid, data=bytes(8), is_extended_id=True)):
        bus.send(msg)
    assert gains() == before
    s = read_status(bus, node, ANSWER_S)
    while s["frames_rejected"] == rejected_before:  # heartbeats keep coming; take a fresh one
        s = read_status(bus, node, ANSWER_S)
    assert (s["frames_rejected"] - rejected_before) % 65536 >= len(cases) + 3
