"""Failing safe (issue 5): watchdogs, e-stop, losses, replays, a blocked
joint, a plant restart. Each test states its pass criterion."""

from __future__ import annotations

import random
import subprocess
import time

import pytest

from armproto import config
from armproto.bus import open_bus
from armhil.client import (GoalWaiter, goal_frame, joint_target_frame, read_counters,
                           read_status, send_command, send_estop, set_param)
from armproto.dbc import decode, encode
from armproto.dbc import frames as protocol_frames
from armproto.ticks import TickClock
from helpers.scripted_plant import FakePlant


def channel():
    return f"239.74.{random.randint(0, 255)}.{random.randint(1, 254)}"


def frames(bus, node, until, wall_s=60.0):
    out = []
    for d in protocol_frames(bus, node, wall_s, poll_s=0.5):
        out.append(d)
        if until(*d):
            return out
    raise AssertionError(f"condition not met within {wall_s} s")


def wait_goal(bus, node, goal_id, xyz, wall_s=60.0):
    w = GoalWaiter(goal_id)
    bus.send(goal_frame(node, goal_id, xyz))
    frames(bus, node, lambda n, s: w.feed(n, s) is not None and (w.final is not None), wall_s)
    return w.final


def test_estop_zero_torque_in_the_next_frame_and_restart_needs_clear_and_enable(make_stack):
    """Pass: the first torque frame after the e-stop's acknowledgement, and all
    after it, are zero with the brake; ENABLE alone is refused."""
    stack, bus = make_stack(lockstep=True)
    node = stack.node
    bus.send(joint_target_frame(node, [0.5, 0.9, -1.0], "move"))
    frames(bus, node, lambda n, s: n == "TORQUE_SETPOINT" and abs(s["TQ_TAU0"]) > 1.0)
    assert send_estop(bus, node) == {"result": "ok", "state": "ESTOP"}   # its COMMAND_ACK
    later = [s for n, s in frames(bus, node, lambda n, s: n == "FW_STATUS") if n == "TORQUE_SETPOINT"]
    assert later, "no torque frame after the e-stop"
    for s in later:
        assert s["TQ_BRAKE"] == 1 and s["TQ_TAU0"] == s["TQ_TAU1"] == s["TQ_TAU2"] == 0
    assert send_command(bus, node, "enable") == {"result": "wrong_state", "state": "ESTOP"}
    assert send_command(bus, node, "clear") == {"result": "ok", "state": "IDLE"}
    assert send_command(bus, node, "enable") == {"result": "ok", "state": "ENABLED"}
    assert wait_goal(bus, node, 12, (1.2, 0.5, 1.4)).status == "reached"


def test_five_percent_encoder_loss_is_counted_and_the_goal_still_reached(make_stack):
    """Pass (real time): no fault; losses counted within 2..10 % of the plant's
    ticks (counted from the encoder ticks themselves, not the clock); the goal
    reached within 2 mm. The encoder timeout is raised to 200 ms so that a
    host stall is not what this test measures (test_faults covers the timeout)."""
    stack, bus = make_stack(lockstep=False, realtime_sched=True,
                            plant_extra=["--drop", "0.05", "--fault-seed", "7"],
                            firmware_extra=["--encoder-timeout-ms", "200"])
    c0 = read_counters(bus, stack.node, 3.0)
    clock = TickClock()
    waiter = GoalWaiter(13)
    bus.send(goal_frame(stack.node, 13, (1.2, 0.5, 1.4)))

    def until(n, s):
        waiter.feed(n, s)
        if n == "ENCODER_FEEDBACK":
            clock.on_encoder(int(s["ENC_TICK"]))
        return waiter.final is not None and clock.step is not None and clock.step >= 3000
    frames(bus, stack.node, until)
    assert waiter.final.status == "reached" and waiter.final.error_mm <= 2.0
    c1 = read_counters(bus, stack.node, 3.0)
    s = read_status(bus, stack.node, 2.0)
    assert s["state"] == "ENABLED" and s["fault"] == "NONE"
    lost = c1["encoder_lost"] - c0["encoder_lost"]
    ticks = clock.step
    print(f"lost {lost} encoder frames of {ticks} plant ticks")
    assert 0.02 * ticks <= lost <= 0.10 * ticks


def test_replayed_repeated_and_out_of_order_frames_are_rejected_and_counted(bare_firmware):
    """Pass: a repeated tick is answered with the identical cached frame and not
    stepped again; replayed (old) and out-of-order ticks get no answer; streamed
    targets with a repeated or old JT_SEQ are not applied; each of the five is
    counted in FC_BAD_SEQUENCE, and nothing else is. When the stream stops, the
    host-timeout watchdog faults."""
    plant = FakePlant(bare_firmware)
    deadline = time.monotonic() + 20
    while plant.collect(0.05) is None:                 # firmware starting up
        assert time.monotonic() < deadline
        plant.send(0)
    plant.tick = 0
    assert send_command(plant.bus, 1, "enable")["result"] == "ok"
    c0 = plant.counters()
    last = plant.step()
    plant.send(plant.tick)                               # repeated
    again = plant.collect()
    assert again is not None and bytes(again.data) == bytes(last.data)
    plant.send(plant.tick - 20)                          # replayed, old
    plant.send(plant.tick - 1)                           # out of order
    assert plant.collect(0.3) is None
    for seq, q1 in ((1, 0.61), (2, 0.62), (3, 0.63), (3, 0.9), (1, 0.9)):
        plant.bus.send(joint_target_frame(1, [0.0, q1, -1.2], "stream", seq))
        plant.step()
        plant.step()                                    # the set point is traced every 2nd tick
    assert plant.last("SETPOINT_TRACE")["SP_Q1"] == pytest.approx(0.63, abs=1e-4)
    c1 = plant.counters()
    assert c1["FC_BAD_SEQUENCE"] - c0["FC_BAD_SEQUENCE"] == 5
    for k in ("FC_BAD_LENGTH", "FC_UNKNOWN_ID", "FC_BAD_FORMAT", "FC_BAD_VALUE", "FC_WRONG_STATE"):
        assert c1[k] == c0[k], k
    assert c1["FC_REJECTED"] - c0["FC_REJECTED"] == 5
    # the stream stopped more than 100 ticks ago (while counting): HOST_TIMEOUT
    plant.seen.clear()
    for _ in range(120):
        plant.step()
    status = plant.last("FW_STATUS")
    assert int(status["FS_STATE"]) == 3 and int(status["FS_FAULT"]) == 7


def test_plant_restart_mid_move_faults_and_recovers_only_after_clear(make_stack):
    """Pass: the restart (tick count and pose start over) puts the firmware in
    FAULT; goals and ENABLE are refused until CLEAR_FAULT."""
    stack, bus = make_stack(lockstep=True, plant_extra=["--restart-at", "4.0:0.2"])
    node = stack.node
    clock = TickClock()
    frames(bus, node, lambda n, s: n == "ENCODER_FEEDBACK" and clock.on_encoder(int(s["ENC_TICK"])) >= 2500)
    bus.send(goal_frame(node, 21, (0.8, -0.6, 1.9)))   # a 1.5 s move, still under way at 4 s
    seen = frames(bus, node, lambda n, s: n == "FW_STATUS" and int(s["FS_STATE"]) == 3, wall_s=60)
    fault = next(s for n, s in reversed(seen) if n == "FW_STATUS")["FS_FAULT"]
    # The restarted plant repeats tick 0 until answered; at 4.0 s the firmware's
    # last tick was 4000 % 128 = 32, so tick 0 is 96 behind: stale, rejected,
    # and the third stale frame in a row is ENCODER_SEQUENCE (never JUMP: the
    # sequence check comes first and latches the fault).
    assert int(fault) == 2
    assert wait_goal(bus, node, 22, (1.2, 0.5, 1.4)).reason == "wrong_state"
    assert send_command(bus, node, "enable")["result"] == "wrong_state"
    assert send_command(bus, node, "clear") == {"result": "ok", "state": "IDLE"}
    assert send_command(bus, node, "enable") == {"result": "ok", "state": "ENABLED"}
    assert wait_goal(bus, node, 23, (1.2, 0.5, 1.4)).status == "reached"


def test_blocked_joint_raises_following_error_and_never_exceeds_the_limit(make_stack):
    """Pass: with joint 1 blocked, a 0.5 rad step raises FOLLOWING_ERROR within
    100 ms + 20 ms; no torque frame beyond the 400 N*m effort limit."""
    stack, bus = make_stack(lockstep=True, plant_extra=["--stall", "1:0:60"])
    node = stack.node
    assert set_param(bus, node, 1, "effort_limit", 400)["result"] == "ok"
    bus.send(joint_target_frame(node, [0.0, 1.1, -1.2], "step", 4))

    def until(n, s):
        return n == "FW_STATUS" and int(s["FS_STATE"]) == 3
    seen = frames(bus, node, until)
    assert next(s for n, s in reversed(seen) if n == "FW_STATUS")["FS_FAULT"] == 4
    taus = [abs(s["TQ_TAU1"]) for n, s in seen if n == "TORQUE_SETPOINT"]
    assert max(taus) <= 400.0 + 0.05
    assert max(taus) >= 399.0                           # it did push, at the limit
    # the tick of the first braked torque frame after the step
    k_step = next(i for i, (n, s) in enumerate(seen)
                  if n == "SETPOINT_TRACE" and abs(s["SP_Q1"] - 1.1) < 1e-3)
    braked = [n == "TORQUE_SETPOINT" and s["TQ_BRAKE"] == 1 for n, s in seen[k_step:]]
    ticks_to_brake = sum(n == "TORQUE_SETPOINT" for n, _ in seen[k_step:k_step + braked.index(True)])
    print(f"following-error fault after {ticks_to_brake} ticks")
    assert ticks_to_brake <= 100 + 20


def test_blocked_joint_for_5s_with_watchdogs_off_keeps_torque_and_integrator_bounded(make_stack):
    """Pass: blocked for 5 s with the following-error and saturation faults off,
    the torque never exceeds the effort limit, and after the release the joint
    overshoots its set point by less than half the step: anti-windup kept the
    integrator from charging up while saturated."""
    stack, bus = make_stack(lockstep=True, plant_extra=["--stall", "1:0:6"],
                            firmware_extra=["--following-error-ms", "0", "--saturation-ms", "0"])
    node = stack.node
    for name, v in (("effort_limit", 400), ("i", 3000), ("i_clamp", 400)):
        assert set_param(bus, node, 1, name, v)["result"] == "ok"
    bus.send(joint_target_frame(node, [0.0, 1.1, -1.2], "step", 5))
    clock = TickClock()
    q1 = []

    def until(n, s):
        if n == "ENCODER_FEEDBACK":
            q1.append((clock.on_encoder(int(s["ENC_TICK"])), s["ENC_Q1"]))
        return clock.step is not None and clock.step >= 9000
    seen = frames(bus, node, until, wall_s=120)
    taus = [abs(s["TQ_TAU1"]) for n, s in seen if n == "TORQUE_SETPOINT"]
    assert max(taus) <= 400.0 + 0.05
    peak = max(q for _, q in q1)
    print(f"peak q1 after release {peak:.4f} (set point 1.1, step 0.5)")
    assert peak < 1.1 + 0.25
    assert read_status(bus, node, 2.0)["state"] == "ENABLED"
