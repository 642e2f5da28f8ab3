"""Every id x DLC with random payloads: a storm of frames into an IDLE
controller through ctypes (build/libctrl_testhook.so over build/libfwcore.so),
and the bad-input cases the storm once found, each kept as a test.

The storm: every standard id 0..0x7FF x DLC 0..8, a sample of 29-bit
extended ids x DLC 0..8 (plus the extended twins of our own ids), RTR and
error frames, and CAN FD lengths 12..64, random payloads (seeded), shuffled
and interleaved with timer ticks: more than 20 000 frames. Pass criteria,
checked frame by frame:
  - no crash; frames_rx counts every frame;
  - frames_rejected grows by exactly what fw_ctrl_on_frame promises: by one
    for a wrong DLC on a known id, RTR / extended / FD / error flags on a
    received id, an unknown id at our node, and a frame its handler refuses
    (e-stop request 0, unknown command, motion command while IDLE, bad
    parameter); by nothing for another node's frames and valid frames;
  - the state stays IDLE except for the legitimate transitions (COMMAND
    ENABLE and ESTOP with request 1, to our node or the node-0 broadcast):
    those are recorded, checked to be exactly those frames, and undone
    (DISABLE, CLEAR_FAULT) so that the storm goes on from IDLE;
  - the control state (set point, trajectory, PID states, torques, goal) is
    unchanged by every frame in IDLE, the parameters only by an accepted
    PARAM_SET; every answer is a well-formed frame of ours; every torque
    frame sent while IDLE is zero with the brake.
"""

from __future__ import annotations

import random

import pytest

from helpers.ctrl import (CART_GOAL, COMMAND, COMMAND_ACK, CMD_CLEAR_FAULT, CMD_DISABLE, CMD_ENABLE, ENABLED,
                          ENCODER, ESTOP, ESTOPPED, FLAG_ERROR, FLAG_EXTENDED, FLAG_FD,
                          FLAG_REMOTE, GOAL_REJECTED, GOAL_STATUS, IDLE, IGNORED_BASES,
                          JOINT_TARGET, NODE_MASK, PARAM_ACK, PARAM_GET, PARAM_SET, RX_LENGTH,
                          TORQUE, TX_LENGTH, BOOT, Ctrl, Frame, load_testhook, cart_goal,
                          goal_status_of, torque_of)

pytestmark = pytest.mark.unit

NODE = 1
FD_LENGTHS = (12, 16, 20, 24, 32, 48, 64)


@pytest.fixture(scope="module")
def hook():
    return load_testhook()


def storm_frames(rng: random.Random) -> list[Frame]:
    def payload(n: int) -> bytes:
        return rng.randbytes(n)

    frames = []
    for can_id in range(0x800):                                  # every standard id x DLC
        for dlc in range(9):
            frames.append(Frame(can_id, 0, payload(dlc)))
        frames.append(Frame(can_id, FLAG_REMOTE, bytes(rng.randrange(9))))  # RTR: no data
    ext_ids = [rng.randrange(1 << 29) for _ in range(300)]
    ext_ids += [(rng.randrange(1 << 25) << 4) | NODE for _ in range(300)]  # at our node
    ext_ids += [base | NODE for base in list(RX_LENGTH)] + [0x123, 0]     # twins of ours
    for can_id in ext_ids:
        for dlc in range(9):
            frames.append(Frame(can_id, FLAG_EXTENDED, payload(dlc)))
    fd_ids = [base | NODE for base in RX_LENGTH] + [rng.randrange(0x800) for _ in range(150)]
    for can_id in fd_ids:
        for n in FD_LENGTHS + (1, 2, 3, 8):
            frames.append(Frame(can_id, FLAG_FD, payload(n)))
    for can_id in [base | NODE for base in RX_LENGTH] + [rng.randrange(0x800) for _ in range(50)]:
        frames.append(Frame(can_id, FLAG_ERROR, payload(rng.randrange(9))))
    for _ in range(8):                                # the legitimate transitions, for sure
        frames.append(Frame(COMMAND | NODE, 0, bytes([CMD_ENABLE, rng.randrange(256)])))
        frames.append(Frame(ESTOP | rng.choice((0, NODE)), 0, bytes([rng.randrange(256) | 1])))
    rng.shuffle(frames)
    return frames


def expected_rejection(f: Frame, answers: list[Frame]) -> tuple[str | None, int]:
    """(cause, count) fw_ctrl_on_frame adds for f in IDLE: the counter of
    fw_ctrl_counters_t that must rise (by count; frames_rejected with it),
    or (None, 0) for a frame that is not rejected."""
    from armhil.fwcore import param_limits

    node = f.id & NODE_MASK
    if node != NODE and not (f.base == ESTOP and node == 0):
        return None, 0                                             # another arm's frame
    if f.flags != 0:
        return "bad_format", 1                                     # no frame of ours looks so
    if f.base in IGNORED_BASES:
        return None, 0                                             # ours to send, or telemetry
    if f.base not in RX_LENGTH:
        return "unknown_id", 1                                     # unknown id at our node
    if len(f.data) != RX_LENGTH[f.base]:
        return "bad_length", 1
    d = f.data
    if f.base == ESTOP:
        return (None, 0) if d[0] & 1 else ("bad_value", 1)
    if f.base == ENCODER:
        return None, 0
    if f.base in (JOINT_TARGET, CART_GOAL):
        return "wrong_state", 1                                    # motion while IDLE
    if f.base == COMMAND:
        return (None, 0) if d[0] in (CMD_ENABLE, CMD_DISABLE, CMD_CLEAR_FAULT) else ("bad_value", 1)
    if f.base == PARAM_GET:
        joint, param = d[1], d[2]
        rows = list(param_limits().values())                       # the firmware's own table
        bad = param >= len(rows) or (rows[param].per_joint and joint > 2)
        return ("bad_value", 1) if bad else (None, 0)
    assert f.base == PARAM_SET
    acks = [a for a in answers if a.base == PARAM_ACK]
    assert len(acks) == 1, f"PARAM_SET {f} answered by {answers}"
    return (None, 0) if acks[0].data[1] >> 4 == 0 else ("bad_value", 1)   # PA_RESULT != OK


def legit_transition(f: Frame) -> int | None:
    """The state an IDLE controller must enter on f, if any."""
    node = f.id & NODE_MASK
    if f.flags != 0 or f.base not in RX_LENGTH or len(f.data) != RX_LENGTH[f.base]:
        return None
    if f.base == ESTOP and (node == NODE or node == 0) and f.data[0] & 1:
        return ESTOPPED
    if f.base == COMMAND and node == NODE and f.data[0] == CMD_ENABLE:
        return ENABLED
    return None


def check_answers(f: Frame | None, answers: list[Frame], state: int) -> None:
    assert len(answers) <= 8
    for a in answers:
        assert a.flags == 0 and a.id & NODE_MASK == NODE, f"answer {a} to {f}"
        assert a.base in TX_LENGTH and len(a.data) == TX_LENGTH[a.base], f"answer {a} to {f}"
        if a.base == TORQUE and state != ENABLED:
            _, brake, tau = torque_of(a)
            assert brake == 1 and tau == (0, 0, 0), f"torque {a} in state {state}"


@pytest.mark.parametrize("lockstep", [False, True], ids=["realtime", "lockstep"])
def test_frame_storm_idle(hook, lockstep):
    rng = random.Random(0x5EED + lockstep)
    ctrl = Ctrl(hook, lockstep=lockstep, node=NODE)
    assert ctrl.state == BOOT
    ctrl.encoder(0)
    assert ctrl.state == IDLE

    frames = storm_frames(rng)
    assert len(frames) >= 10_000
    control, params = ctrl.control_bytes(), ctrl.params_bytes()
    set_point = ctrl.set_point()
    seen = {"wrong_dlc_known_id": 0, "rtr": 0, "extended_at_our_node": 0, "unknown_at_our_node": 0,
            "fd": 0, "transitions": 0, "param_set_ok": 0}
    rx0 = ctrl.counters()[0]
    for n, f in enumerate(frames):
        before, causes_before = ctrl.counters(), ctrl.causes()
        answers = ctrl.send(f)
        after, causes = ctrl.counters(), ctrl.causes()
        assert after[0] == before[0] + 1, f"frames_rx did not count {f}"
        cause, want = expected_rejection(f, answers)
        got = after[1] - before[1]
        assert got == want, f"frames_rejected +{got} (want +{want}) for {f}"
        rose = {k: causes[k] - causes_before[k] for k in causes if causes[k] != causes_before[k]}
        assert rose == ({cause: want} if want else {}), f"counted as {rose}, want {cause} for {f}"
        assert after[1] == sum(causes.values()), "frames_rejected is not the sum of its causes"
        ours = f.id & NODE_MASK == NODE
        if got and ours and f.base in RX_LENGTH and f.flags == 0 and len(f.data) != RX_LENGTH[f.base]:
            seen["wrong_dlc_known_id"] += 1
        if got and ours and f.flags & FLAG_REMOTE:
            seen["rtr"] += 1
        if got and ours and f.flags & FLAG_EXTENDED:
            seen["extended_at_our_node"] += 1
        if got and ours and f.flags & FLAG_FD:
            seen["fd"] += 1
        if got and ours and f.flags == 0 and f.base not in RX_LENGTH and f.base not in IGNORED_BASES:
            seen["unknown_at_our_node"] += 1
        check_answers(f, answers, ctrl.state)

        target = legit_transition(f)
        if target is not None:
            assert ctrl.state == target, f"{f} should have entered state {target}"
            seen["transitions"] += 1
            undo = CMD_DISABLE if target == ENABLED else CMD_CLEAR_FAULT
            ctrl.command(undo)
            assert ctrl.state == IDLE
            control, set_point = ctrl.control_bytes(), ctrl.set_point()
        else:
            assert ctrl.state == IDLE, f"{f} changed the state to {ctrl.state}"
            assert ctrl.set_point() == set_point, f"{f} moved the set point while IDLE"
            assert ctrl.control_bytes() == control, f"{f} changed the control state while IDLE"
        new_params = ctrl.params_bytes()
        if new_params != params:
            assert f.base == PARAM_SET and ours and want == 0, f"{f} changed the parameters"
            seen["param_set_ok"] += 1
            params = new_params
        if n % 16 == 0:                                            # the timer keeps running
            check_answers(None, ctrl.tick(), ctrl.state)
            assert ctrl.state == IDLE and ctrl.control_bytes() == control
    # every frame counted (the undo commands included)
    assert ctrl.counters()[0] - rx0 == len(frames) + seen["transitions"]
    for what in ("wrong_dlc_known_id", "rtr", "extended_at_our_node", "unknown_at_our_node", "fd",
                 "transitions"):
        assert seen[what] > 0, f"the storm had no {what} frame: {seen}"


# ---- bad input the storm found (each a regression test) ----------------------

@pytest.mark.parametrize("flag", [FLAG_EXTENDED, FLAG_REMOTE, FLAG_FD, FLAG_ERROR],
                         ids=["extended", "rtr", "fd", "error"])
def test_flagged_frames_on_our_tx_ids_are_counted(hook, flag):
    """An extended (or RTR/FD/error) frame whose id equals one of our
    transmit ids | node is not our frame: it is an extended/standard mismatch
    at our node and must be counted, like the same flags on a received id
    (the flag check comes before the transmit ids are passed over)."""
    ctrl = Ctrl(hook, node=NODE)
    ctrl.encoder(0)
    for base in sorted(IGNORED_BASES):
        before = ctrl.counters()[1]
        assert ctrl.frame(base, bytes(8), flags=flag) == []
        assert ctrl.counters()[1] == before + 1, f"id 0x{base | NODE:x} flags {flag} not counted"


def test_unreachable_goal_is_counted(hook):
    """A goal outside the workspace is refused with a reason frame and, like
    every refused frame ("counted always"; JOINT_TARGET beyond the limits
    is), counted in frames_rejected."""
    ctrl = Ctrl(hook, node=NODE)
    ctrl.encoder(0)
    ctrl.command(CMD_ENABLE)
    assert ctrl.state == ENABLED
    before = ctrl.counters()[1]
    answers = ctrl.frame(CART_GOAL, cart_goal(3.0, 0.0, 1.0, goal_id=9))
    status = [goal_status_of(a) for a in answers if a.base == GOAL_STATUS]
    assert status == [(9, GOAL_REJECTED, 1)]                       # OUTSIDE_OUTER_SHELL
    assert ctrl.counters()[1] == before + 1, "unreachable goal not counted in frames_rejected"


@pytest.mark.parametrize("stop", ["estop", "disable"])
def test_lockstep_resend_after_stop_has_zero_torque(hook, stop):
    """Lockstep answers a resent encoder tick with the cached TORQUE_SETPOINT.
    After an e-stop (or DISABLE) the cache still holds the ENABLED answer:
    the resend must carry zero torque and the brake (fw/ctrl.h: outside
    ENABLED the torque is zero; an e-stop is zero torque in the next
    torque frame)."""
    ctrl = Ctrl(hook, lockstep=True, node=NODE)
    ctrl.encoder(0)
    ctrl.command(CMD_ENABLE)
    # a STEP target (JT_MODE 1) of q0 = 2 rad (Q16 131072), q1 = q2 = 0: the PID pushes hard
    ctrl.frame(JOINT_TARGET, (131072 | 1 << 57 | 3 << 59).to_bytes(8, "little"))
    answers = ctrl.encoder(1)
    _, brake, tau = torque_of(next(a for a in answers if a.base == TORQUE))
    assert brake == 0 and tau != (0, 0, 0)
    if stop == "estop":
        ctrl.estop()
    else:
        ctrl.command(CMD_DISABLE)
    assert ctrl.state != ENABLED
    answers = ctrl.encoder(1)                                      # the plant resends tick 1
    torque = [torque_of(a) for a in answers if a.base == TORQUE]
    assert len(torque) == 1
    tick, brake, tau = torque[0]
    assert (tick, brake, tau) == (1, 1, (0, 0, 0)), \
        f"resend after {stop} answered with brake {brake}, torque {tau} (0.1 N*m)"


def test_estop_before_first_encoder_frame_latches(hook):
    """An e-stop in BOOT enters ESTOP; the first encoder frame must not
    leave it (only CLEAR_FAULT does)."""
    ctrl = Ctrl(hook, node=NODE)
    ctrl.estop()
    assert ctrl.state == ESTOPPED
    ctrl.encoder(0)
    assert ctrl.state == ESTOPPED, f"first encoder frame moved ESTOP to state {ctrl.state}"


def test_no_enable_without_encoder_feedback(hook):
    """ESTOP then CLEAR_FAULT before any encoder frame gives IDLE without a
    reading: ENABLE must be refused until an encoder frame has been seen (it
    would track a set point of zeros, and in real time no encoder watchdog
    runs before the first frame)."""
    ctrl = Ctrl(hook, node=NODE)
    ctrl.estop()
    ctrl.command(CMD_CLEAR_FAULT)
    ack = [a for a in ctrl.command(CMD_ENABLE, seq=5) if a.base == COMMAND_ACK]
    assert ctrl.state != ENABLED, "ENABLED without any encoder frame"
    assert ack and ack[0].data[2] & 0x0F != 0, "ENABLE acknowledged as OK without feedback"
    for _ in range(100):                                           # and no torque either way
        for a in ctrl.tick():
            assert a.base != TORQUE
