"""Gains changed over CAN while the arm moves; bad gain frames."""

from __future__ import annotations

import can
import numpy as np
import pytest

from armhil.client import get_param, joint_target_frame, read_status, set_param
from armproto.dbc import decode, frame_id
from armproto.ticks import TickClock


def collect(bus, node, n_ticks, on_tick=None):
    """Per tick: encoder q1, set point q1 (trace, every 2nd tick), torque 1;
    and the tick index at which each PARAM_ACK arrived."""
    clock = TickClock()
    q, sp, tau, acks = {}, {}, {}, []
    while True:
        rx = bus.recv(timeout=2.0)
        assert rx is not None, "bus went silent"
        d = decode(rx, node)
        if d is None:
            continue
        name, s = d
        if name == "ENCODER_FEEDBACK":
            k = clock.on_encoder(int(s["ENC_TICK"]))
            q[k] = s["ENC_Q1"]
            if on_tick:
                on_tick(k)
            if k >= n_ticks:
                return q, sp, tau, acks
        elif name == "SETPOINT_TRACE" and clock.step is not None:
            sp[clock.place(int(s["SP_TICK"]))] = s["SP_Q1"]
        elif name == "TORQUE_SETPOINT" and clock.step is not None:
            tau[clock.place(int(s["TQ_TICK"]))] = s["TQ_TAU1"]
        elif name == "PARAM_ACK":
            acks.append(clock.step)


def param_frame(node, joint, param, value_q16, seq):
    from armproto.dbc import encode
    return encode("PARAM_SET", node, PS_SEQ=seq, PS_JOINT=joint, PS_PARAM=param,
                  PS_VALUE=value_q16 / 65536)


@pytest.mark.parametrize("gain,old,new", [("i", 2000.0, 8000.0), ("p", 6000.0, 20000.0)])
def test_gain_change_mid_move_has_no_bump_beyond_its_own_effect(lockstep_stack, gain, old, new):
    stack, bus = lockstep_stack
    node = stack.node
    assert set_param(bus, node, 1, gain, old)["result"] == "ok"
    # a 50 Hz derivative filter takes the encoder-quantisation jitter out of the
    # torque, so that a jump of a few N*m is measurable
    assert set_param(bus, node, 1, "d_filter_hz", 50)["result"] == "ok"
    q_now = [0.0, 0.6, -1.2]
    bus.send(joint_target_frame(node, [q_now[0], q_now[1] + 0.8, q_now[2]], "move", 3))
    sent = {}

    def on_tick(k):
        if k == 400 and not sent:   # mid-move
            bus.send(param_frame(node, 1, {"p": 0, "i": 1}[gain], round(new * 65536), 77))
            sent["k"] = k
    q, sp, tau, acks = collect(bus, node, 900, on_tick)
    assert acks, "no PARAM_ACK"
    ks = acks[-1] + 1                       # first torque computed with the new gain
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
    assert get_param(bus, node, 1, gain)["value"] == pytest.approx(new)


def test_bad_gain_frames_are_rejected_and_leave_the_gains_alone(lockstep_stack):
    stack, bus = lockstep_stack
    node = stack.node
    before = {(j, g): get_param(bus, node, j, g)["value"] for j in range(3) for g in ("p", "i", "d", "i_clamp")}
    rejected_before = read_status(bus, node, 2.0)["frames_rejected"]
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
    after = {(j, g): get_param(bus, node, j, g)["value"] for j in range(3) for g in ("p", "i", "d", "i_clamp")}
    assert after == before
    s = read_status(bus, node, 2.0)
    while s["frames_rejected"] == rejected_before:  # heartbeats keep coming; take a fresh one
        s = read_status(bus, node, 2.0)
    assert (s["frames_rejected"] - rejected_before) % 65536 >= len(cases) + 3
