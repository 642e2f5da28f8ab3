"""Every fault code of FS_FAULT provoked on the real firmware, each asserted
exactly: the code, the tick it was raised on (counted in control ticks from
the cause), zero torque and the brake from that tick on, and the way out
(CLEAR_FAULT, then ENABLE, and torque again). Thresholds are read from
configs/rates.toml, the configuration the firmware was started with.

Lockstep faults use a scripted plant (helpers.scripted_plant.FakePlant, the
`plant` fixture): the test chooses every encoder frame. ENCODER_TIMEOUT only
exists in real time; it is provoked on the real plant (--stop-encoder) and
counted in the firmware's own ticks."""

from __future__ import annotations

import pytest

from armproto import config
from armproto.dbc import codes
from armhil.client import joint_target_frame, read_status, send_command
from helpers.bus import ANSWER_S, WAIT_S
from helpers.scripted_plant import HOME, stopped, torque

pytestmark = pytest.mark.stack

FAULT = codes("FW_STATUS", "FS_FAULT")
RATES = config.rates()
SAFETY = RATES["safety"]
TICK_S = 1.0 / RATES["control_hz"]


def ticks(ms: float) -> int:
    return round(ms * 1e-3 / TICK_S)


def status(plant) -> dict:
    """The next heartbeat, stepping the scripted plant (lockstep heartbeats
    come every status_divider ticks)."""
    plant.seen.clear()
    for _ in range(round(RATES["control_hz"] / RATES["status_hz"]) + 2):   # one more: seen a step late
        assert plant.step(plant_q(plant)) is not None
        for n, s in plant.seen:
            if n == "FW_STATUS":
                return s
    raise AssertionError("no FW_STATUS heartbeat")


def plant_q(plant):
    return getattr(plant, "q", HOME)


def assert_way_out(plant):
    """FAULT stays latched (ENABLE refused) until CLEAR_FAULT; then ENABLE gives torque back."""
    s = status(plant)
    assert int(s["FS_STATE"]) == 3
    assert plant.command("enable")["result"] == "wrong_state"
    assert stopped(plant.step(plant_q(plant)))
    assert plant.command("clear") == {"result": "ok", "state": "IDLE"}
    assert plant.command("enable") == {"result": "ok", "state": "ENABLED"}
    assert torque(plant.step(plant_q(plant)))["TQ_BRAKE"] == 0


def run_until_stop(plant, q_of_tick, limit: int) -> int:
    """Step with q_of_tick(k) (k = 1, 2, ...) until an answer is a stop; its k."""
    for k in range(1, limit + 1):
        plant.q = q_of_tick(k)
        a = plant.step(plant.q)
        assert a is not None, f"no answer at tick {k}"
        if stopped(a):
            return k
    raise AssertionError(f"no stop within {limit} ticks")


def test_encoder_sequence_on_the_skipped_tick(plant):
    plant.boot()
    for _ in range(5):
        assert not stopped(plant.step())
    plant.tick += 1                                  # the plant stepped without the firmware
    assert stopped(plant.step())                     # answered with the stop on that very tick
    assert int(status(plant)["FS_FAULT"]) == FAULT["encoder_sequence"]
    assert_way_out(plant)


def test_encoder_jump_on_the_tick_of_the_jump(plant):
    plant.boot()
    limit = SAFETY["encoder_jump_rad"]
    assert not stopped(plant.step((0.0, 0.6 + 0.8 * limit, -1.2)))   # plausible: no fault
    assert not stopped(plant.step((0.0, 0.6 + 0.8 * limit, -1.2)))
    plant.q = (0.0, 0.6 + 0.8 * limit + 1.2 * limit, -1.2)            # one tick, 1.2x the limit
    assert stopped(plant.step(plant.q))
    assert int(status(plant)["FS_FAULT"]) == FAULT["encoder_jump"]
    assert_way_out(plant)


def test_following_error_after_exactly_its_time(plant):
    """The set point steps 0.35 rad (beyond the 0.3 rad limit) on joint 0 and
    the scripted arm does not move: the stop comes on the tick the error has
    lasted following_error_ms, not one earlier."""
    plant.boot()
    assert SAFETY["following_error_rad"] < 0.35
    plant.bus.send(joint_target_frame(1, [0.35, 0.6, -1.2], "step", 3))
    k = run_until_stop(plant, lambda k: HOME, 10 * ticks(SAFETY["following_error_ms"]))
    assert k == ticks(SAFETY["following_error_ms"])
    assert int(status(plant)["FS_FAULT"]) == FAULT["following_error"]
    assert_way_out(plant)


def test_joint_limit_on_the_first_tick_beyond_the_margin(plant):
    """Joint 2 creeps past its limit by 0.005 rad a tick from a pose inside the
    margin: the stop comes on the first reading beyond limit + margin."""
    q_max = config.robot()["geometry"]["joint_max_rad"][2]
    margin = SAFETY["joint_limit_margin_rad"]
    start = q_max + margin / 2
    plant.boot(q=(0.0, 0.6, start))
    q_of = lambda k: (0.0, 0.6, start + 0.005 * k)              # noqa: E731
    k = run_until_stop(plant, q_of, 100)
    assert q_of(k)[2] > q_max + margin + 1e-4 and q_of(k - 1)[2] <= q_max + margin + 1e-4
    assert int(status(plant)["FS_FAULT"]) == FAULT["joint_limit"]
    # still beyond the limit, ENABLE faults again at once: the way out starts
    # with moving the arm back inside (here the scripted arm, 5 mrad a tick)
    plant.q = q_of(k)
    assert plant.command("clear")["result"] == "ok"
    assert plant.command("enable")["result"] == "ok"
    assert stopped(plant.step(plant.q))
    assert int(status(plant)["FS_FAULT"]) == FAULT["joint_limit"]
    while plant.q[2] > start:
        plant.q = (0.0, 0.6, max(start, plant.q[2] - 0.005))
        assert stopped(plant.step(plant.q))
    assert_way_out(plant)


def test_torque_saturation_after_exactly_its_time(plant):
    """With joint 0's effort limit at 100 N*m, a 0.2 rad step (below the
    following-error limit) holds the PID at the limit: after saturation_ms of
    answers at the limit the next tick is stopped (saturation is the PID's
    output, so a tick's check sees the ticks before it)."""
    plant.boot()
    # effort_limit may not go below i_clamp (neither moves the other): the clamp first
    assert plant.set_param(0, "i_clamp", 100.0) == {"result": "ok", "value": 100.0}
    assert plant.set_param(0, "effort_limit", 100.0) == {"result": "ok", "value": 100.0}
    plant.bus.send(joint_target_frame(1, [0.2, 0.6, -1.2], "step", 4))
    at_limit = []
    n = ticks(SAFETY["saturation_ms"])
    for k in range(1, n + 2):
        a = plant.step(HOME)
        if stopped(a):
            break
        at_limit.append(abs(torque(a)["TQ_TAU0"]))
    assert k == n + 1 and len(at_limit) == n, f"stopped on tick {k}, saturation_ms is {n} ticks"
    assert all(t == pytest.approx(100.0, abs=0.05) for t in at_limit)
    assert int(status(plant)["FS_FAULT"]) == FAULT["torque_saturation"]
    assert plant.set_param(0, "effort_limit", 3000.0)["result"] == "ok"
    assert_way_out(plant)


def test_host_timeout_one_tick_after_its_time(plant):
    """One streamed set point, then none: the stop comes on the first tick
    after host_timeout_ms without a new one."""
    plant.boot()
    plant.bus.send(joint_target_frame(1, [0.0, 0.61, -1.2], "stream", 1))
    k = run_until_stop(plant, lambda k: HOME, 10 * ticks(SAFETY["host_timeout_ms"]))
    assert k == ticks(SAFETY["host_timeout_ms"]) + 1
    assert int(status(plant)["FS_FAULT"]) == FAULT["host_timeout"]
    assert_way_out(plant)


def test_encoder_timeout_in_real_time(make_stack):
    """The real plant stops its encoder frames: the firmware's torque frames
    computed after the last encoder frame (they echo its tick) are a steady
    encoder_timeout_ms of ticks, then stops; the way out as always."""
    from armproto.dbc import frames

    stack, bus = make_stack(lockstep=False, realtime_sched=True,
                            plant_extra=["--stop-encoder", "3.0:4.0"])
    seen = []
    for d in frames(bus, stack.node, WAIT_S):
        seen.append(d)
        if d[0] == "FW_STATUS" and int(d[1]["FS_STATE"]) == 3:
            break
    assert int(seen[-1][1]["FS_FAULT"]) == FAULT["encoder_timeout"]
    last = max(i for i, (n, _) in enumerate(seen) if n == "ENCODER_FEEDBACK")
    last_tick = int(seen[last][1]["ENC_TICK"])
    after = [s for n, s in seen[max(0, last - 20):]
             if n == "TORQUE_SETPOINT" and int(s["TQ_TICK"]) == last_tick]
    first = next(k for k, s in enumerate(after) if s["TQ_BRAKE"] == 1)
    # encoder_timeout_ms of ticks still work on the last sample; the next one,
    # the first beyond the timeout, is the stop
    assert first == ticks(RATES["encoder_timeout_ms"]), [s["TQ_BRAKE"] for s in after]
    assert all(s["TQ_BRAKE"] == 1 and s["TQ_TAU0"] == s["TQ_TAU1"] == s["TQ_TAU2"] == 0
               for s in after[first:])
    assert send_command(bus, stack.node, "enable", timeout_s=ANSWER_S)["result"] == "wrong_state"
    for n, sig in frames(bus, stack.node, WAIT_S):   # until the firmware uses encoder frames again
        if n == "TORQUE_SETPOINT" and int(sig["TQ_TICK"]) != last_tick:
            break
    assert send_command(bus, stack.node, "clear", timeout_s=ANSWER_S) == {"result": "ok", "state": "IDLE"}
    assert send_command(bus, stack.node, "enable", timeout_s=ANSWER_S) == {"result": "ok", "state": "ENABLED"}
    s = read_status(bus, stack.node, ANSWER_S)
    assert s["state"] == "ENABLED" and s["fault"] == "NONE"
