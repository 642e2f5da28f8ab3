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
from armhil.stack import firmware_cmd
from armproto.ticks import TickClock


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


def test_encoder_stop_faults_within_20ms_and_a_tick(make_stack):
    """Pass: at most 20 + 1 torque frames (firmware ticks) after the last encoder
    frame, every torque frame carries zero torque and the brake; motion is
    rejected until CLEAR_FAULT."""
    stack, bus = make_stack(lockstep=False, plant_extra=["--stop-encoder", "6.0:7.0"])
    seen = frames(bus, stack.node, lambda n, s: n == "FW_STATUS" and int(s["FS_STATE"]) == 3,
                  wall_s=30)
    # Torque frames echo the tick of the encoder frame they used, so the
    # frames computed after the last encoder frame are those echoing its tick
    # (the host's view of the order of two senders' frames may differ by one).
    last_enc = max(i for i, (n, _) in enumerate(seen) if n == "ENCODER_FEEDBACK")
    last_tick = int(seen[last_enc][1]["ENC_TICK"])
    after = [s for n, s in seen[last_enc - 10:]
             if n == "TORQUE_SETPOINT" and int(s["TQ_TICK"]) == last_tick]
    first_brake = next(k for k, s in enumerate(after) if s["TQ_BRAKE"] == 1)
    print(f"brake in torque frame {first_brake + 1} after the last encoder frame")
    assert first_brake + 1 <= 21
    tail = frames(bus, stack.node, lambda n, s: n == "FW_STATUS")
    s = read_status(bus, stack.node, 2.0)
    assert s["state"] == "FAULT" and s["fault"] == "ENCODER_TIMEOUT"
    for n, sig in tail:
        if n == "TORQUE_SETPOINT":
            assert sig["TQ_BRAKE"] == 1 and sig["TQ_TAU0"] == sig["TQ_TAU1"] == sig["TQ_TAU2"] == 0
    assert wait_goal(bus, stack.node, 11, (1.2, 0.5, 1.4)).reason == "wrong_state"
    assert send_command(bus, stack.node, "enable")["result"] == "wrong_state"
    time.sleep(1.5)                                    # the encoder comes back at 7 s
    assert send_command(bus, stack.node, "clear") == {"result": "ok", "state": "IDLE"}
    assert send_command(bus, stack.node, "enable") == {"result": "ok", "state": "ENABLED"}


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
    """Pass (real time): no fault; losses counted within 2..10 % of the ticks
    run; the goal reached within 2 mm."""
    stack, bus = make_stack(lockstep=False, plant_extra=["--drop", "0.05", "--fault-seed", "7"])
    c0 = read_counters(bus, stack.node, 3.0)
    t0 = time.monotonic()
    final = wait_goal(bus, stack.node, 13, (1.2, 0.5, 1.4))
    assert final.status == "reached" and final.error_mm <= 2.0
    time.sleep(max(0.0, 3.0 - (time.monotonic() - t0)))
    c1 = read_counters(bus, stack.node, 3.0)
    s = read_status(bus, stack.node, 2.0)
    assert s["state"] == "ENABLED" and s["fault"] == "NONE"
    lost = c1["encoder_lost"] - c0["encoder_lost"]
    ticks = c1["frames_rx"] - c0["frames_rx"]   # mostly encoder frames, at 1 kHz
    print(f"lost {lost} encoder frames of ~{ticks}")
    assert 0.02 * ticks <= lost <= 0.10 * ticks


@pytest.fixture
def bare_firmware(bus_channel, tmp_path):
    """The firmware in lockstep with the test as its plant."""
    interface, _ = bus_channel
    ch = channel()
    cmd = firmware_cmd(interface, ch, 1, True, config.gains("default"), config.robot(),
                       config.rates())
    log = open(tmp_path / "fw.log", "w")
    p = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
    bus = open_bus(interface, ch)
    try:
        yield bus
    finally:
        p.terminate()
        p.wait(10)
        bus.shutdown()


def enc(tick, q=(0.0, 0.6, -1.2)):
    return encode("ENCODER_FEEDBACK", 1, ENC_TICK=tick, ENC_Q0=q[0], ENC_Q1=q[1], ENC_Q2=q[2])


def answer(bus, timeout=1.0):
    """The next TORQUE_SETPOINT, or None."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        rx = bus.recv(timeout=0.05)
        d = decode(rx, 1) if rx is not None else None
        if d and d[0] == "TORQUE_SETPOINT":
            return rx, d[1]
    return None


class FakePlant:
    """The test as the firmware's lockstep plant: one encoder frame, one answer."""

    def __init__(self, bus):
        self.bus, self.tick, self.seen = bus, -1, []

    def send(self, tick, q=(0.0, 0.6, -1.2)):
        self.bus.send(enc(tick % 128, q))

    def step(self, q=(0.0, 0.6, -1.2)):
        """Next tick; returns the torque answer's raw frame (or None) and keeps
        every other frame the firmware sent meanwhile in self.seen."""
        self.tick += 1
        self.send(self.tick, q)
        return self.collect()

    def collect(self, timeout=1.0):
        deadline = time.monotonic() + timeout
        got = None
        while time.monotonic() < deadline:
            rx = self.bus.recv(timeout=0.02 if got else 0.05)
            if rx is None:
                if got is not None:
                    return got
                continue
            d = decode(rx, 1)
            if d is None:
                continue
            self.seen.append(d)
            if d[0] == "TORQUE_SETPOINT" and got is None:
                got = rx
        return got

    def counters(self):
        """Step until all four FW_COUNTERS pages are fresh; merged counters."""
        self.seen.clear()
        pages = {}
        while len(pages) < 4:
            assert self.step() is not None
            for n, sig in self.seen:
                if n == "FW_COUNTERS":
                    pages[int(sig["FC_PAGE"])] = sig
            self.seen.clear()
        return {k: int(v) for p in pages.values() for k, v in p.items()}

    def last(self, name):
        return next(sig for n, sig in reversed(self.seen) if n == name)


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
    print("fault after the plant restart:", fault)
    assert int(fault) in (2, 3)                         # ENCODER_SEQUENCE or ENCODER_JUMP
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
