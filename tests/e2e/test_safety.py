"""Failing safe: watchdogs, e-stop, losses, replays, a blocked joint, a plant
restart. Each test states its pass criterion.

What needs only lockstep physics runs on the rig (armrig.Rig: deterministic,
every frame at its tick, no wall-clock waits); the scripted plant (the
`plant` fixture) chooses every encoder frame; real time and a plant process
that restarts run on a Stack. Encoder loss in free-running real time, which
needs the machine to itself: test_safety_realtime_soak.py."""

from __future__ import annotations

import numpy as np
import pytest

from armhil.client import GoalWaiter, goal_frame, joint_target_frame, send_command
from armproto.ticks import TickClock
from armrig import expect
from helpers.bus import ANSWER_S, pump

pytestmark = pytest.mark.stack


def wait_goal(bus, node, goal_id, xyz):
    """A goal sent over a Stack's bus, and its final status."""
    w = GoalWaiter(goal_id)
    bus.send(goal_frame(node, goal_id, xyz))
    pump(bus, node, lambda n, s: w.feed(n, s) is not None and w.final is not None)
    return w.final


def test_estop_zero_torque_in_the_next_frame_and_restart_needs_clear_and_enable(rig):
    """Pass: the torque answering the tick after the e-stop, and every one
    after it, is zero with the brake; the e-stop is acknowledged; ENABLE alone
    is refused; CLEAR, ENABLE and a goal is reached."""
    rig.enable()
    rig.joint_target([0.5, 0.9, -1.0], "move")
    rig.run(until=lambda r: abs(r.plant.applied_torques[0]) > 1.0, max_ticks=2000)
    stop = rig.tick
    ack = rig.estop(wait=True)
    assert (ack.result, ack.state) == ("ok", "ESTOP")                # its COMMAND_ACK
    rig.run(ticks=150)                                               # a heartbeat or more
    expect.torque_zero_within(rig, after_tick=stop, ticks=1)
    ack = rig.command("enable")
    assert (ack.result, ack.state) == ("wrong_state", "ESTOP")
    ack = rig.command("clear")
    assert (ack.result, ack.state) == ("ok", "IDLE")
    rig.enable()
    assert rig.wait_goal(rig.goal(1.2, 0.5, 1.4)).status == "reached"


def test_replayed_repeated_and_out_of_order_frames_are_rejected_and_counted(plant):
    """Pass: a repeated tick is answered with the identical cached frame and not
    stepped again; replayed (old) and out-of-order ticks get no answer; streamed
    targets with a repeated or old JT_SEQ are not applied; each of the five is
    counted in FC_BAD_SEQUENCE, and nothing else is. When the stream stops, the
    host-timeout watchdog faults."""
    plant.boot()
    c0 = plant.counters()
    last = plant.step()
    plant.send(plant.tick)                               # repeated
    again = plant.collect(tick=plant.tick)
    assert again is not None and bytes(again.data) == bytes(last.data)
    plant.send(plant.tick - 20)                          # replayed, old
    plant.send(plant.tick - 1)                           # out of order
    assert plant.collect(0.3) is None                    # no answer (of any tick)
    for seq, q1 in ((1, 0.61), (2, 0.62), (3, 0.63), (3, 0.9), (1, 0.9)):
        plant.bus.send(joint_target_frame(1, [0.0, q1, -1.2], "stream", seq))
        plant.step()
        plant.step()                                    # the set point is traced every 2nd tick
    plant.step()                                        # the last step's frames in seen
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
    pump(bus, node, lambda n, s: n == "ENCODER_FEEDBACK" and clock.on_encoder(int(s["ENC_TICK"])) >= 2500)
    bus.send(goal_frame(node, 21, (0.8, -0.6, 1.9)))   # a 1.5 s move, still under way at 4 s
    seen = pump(bus, node, lambda n, s: n == "FW_STATUS" and int(s["FS_STATE"]) == 3)
    fault = next(s for n, s in reversed(seen) if n == "FW_STATUS")["FS_FAULT"]
    # The restarted plant repeats tick 0 until answered; at 4.0 s the firmware's
    # last tick was 4000 % 128 = 32, so tick 0 is 96 behind: stale, rejected,
    # and the third stale frame in a row is ENCODER_SEQUENCE (never JUMP: the
    # sequence check comes first and latches the fault).
    assert int(fault) == 2
    assert wait_goal(bus, node, 22, (1.2, 0.5, 1.4)).reason == "wrong_state"
    assert send_command(bus, node, "enable", timeout_s=ANSWER_S)["result"] == "wrong_state"
    assert send_command(bus, node, "clear", timeout_s=ANSWER_S) == {"result": "ok", "state": "IDLE"}
    assert send_command(bus, node, "enable", timeout_s=ANSWER_S) == {"result": "ok", "state": "ENABLED"}
    assert wait_goal(bus, node, 23, (1.2, 0.5, 1.4)).status == "reached"


def test_blocked_joint_raises_following_error_and_never_exceeds_the_limit(rig):
    """Pass: with joint 1 blocked, a 0.5 rad step raises FOLLOWING_ERROR within
    100 ms + 20 ms (counted in ticks from the set point's step to the first
    braked torque frame); no torque frame beyond the 400 N*m effort limit,
    and it did push at the limit."""
    rig.stall(1, ticks=60_000)
    rig.enable()
    assert rig.set_param("effort_limit", 400, joint=1).result == "ok"
    k0 = rig.tick
    rig.joint_target([0.0, 1.1, -1.2], "step")
    rig.run(until=lambda r: r.state == "FAULT", max_ticks=5000)
    assert rig.fault == "FOLLOWING_ERROR"
    tq = rig.run_data.signals("TORQUE_SETPOINT")
    taus = np.abs(tq["TQ_TAU1"][tq["tick"] > k0])
    assert taus.max() <= 400.0 + 0.05
    assert taus.max() >= 399.0                          # it did push, at the limit
    sp = rig.run_data.signals("SETPOINT_TRACE")
    stepped = (sp["tick"] > k0) & (np.abs(sp["SP_Q1"] - 1.1) < 1e-3)
    assert stepped.any(), "the step never reached the set point"
    k_step = int(sp["tick"][np.argmax(stepped)])
    braked = tq["tick"][(tq["tick"] >= k_step) & (tq["TQ_BRAKE"] == 1)]
    ticks_to_brake = int(braked[0]) - k_step
    print(f"following-error fault after {ticks_to_brake} ticks")
    assert 0 < ticks_to_brake <= 100 + 20


@pytest.mark.armhil_rig(firmware_args=["--following-error-ms", "0", "--saturation-ms", "0"])
def test_blocked_joint_for_5s_with_watchdogs_off_keeps_torque_and_integrator_bounded(rig):
    """Pass: blocked for 5 s with the following-error and saturation faults off,
    the torque never exceeds the effort limit, and after the release the joint
    overshoots its set point by less than half the step: anti-windup kept the
    integrator from charging up while saturated."""
    rig.stall(1, ticks=6000)
    rig.enable()
    for name, v in (("effort_limit", 400), ("i", 3000), ("i_clamp", 400)):
        assert rig.set_param(name, v, joint=1).result == "ok"
    rig.joint_target([0.0, 1.1, -1.2], "step")
    rig.run(until=lambda r: r.tick >= 9000, max_ticks=9000)
    expect.bounded(rig, "TQ_TAU1", 400.0 + 0.05)
    _, q1 = rig.run_data.signal("ENC_Q1")
    peak = float(q1.max())
    print(f"peak q1 after release {peak:.4f} (set point 1.1, step 0.5)")
    assert peak < 1.1 + 0.25
    expect.state(rig, "ENABLED")
