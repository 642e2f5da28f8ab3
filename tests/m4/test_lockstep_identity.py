"""Bit identity in lockstep: the Linux armfw and the M4 image, each on the
bus (the image through python -m armhil.m4), fed the same frames answer
with the same frames, byte for byte, tick by tick.

The input is recorded from a closed-loop run of armfw against the PyBullet
plant (enable, a Cartesian goal reached, a thousand ticks), with frames a
firmware must reject mixed in (an extended id, a remote frame, an unknown
id, a wrong length, another node's frame, an undecodable datagram), then
replayed open loop to the image: TORQUE_SETPOINT, SETPOINT_TRACE, FW_STATUS,
FW_COUNTERS, GOAL_STATUS and COMMAND_ACK must all be equal."""

from __future__ import annotations

import socket

import can
import pytest

from armhil import m4
from armproto.dbc import NODE_MASK, decode_fields

pytestmark = pytest.mark.stack

NODE = 1
TICKS = 1000
EXT, RTR, GARBAGE = 1 << 29, 1 << 30, -1


def _odd_events(udp: bool) -> dict[int, list[tuple[int, bytes]]]:
    ev = m4.scenario_events(NODE)
    odd = {
        3: [(EXT | 0x1000_0000 | NODE, b"\x01\x02")],      # extended id with our node bits
        4: [(RTR | 0x050 | NODE, b"")],                      # a remote COMMAND
        6: [(0x100 | NODE, b"\x00")],                        # an id of ours the DBC lacks
        7: [(0x050 | NODE, b"\x01")],                        # COMMAND of the wrong length
        8: [(0x010 | 2, bytes(8))],                          # another node's encoder frame
    }
    if udp:
        odd[9] = [(GARBAGE, b"\x92\x01 not a python-can datagram")]
    for k, frames in odd.items():
        ev.setdefault(k, [])[:0] = frames
    return ev


def _sender(bus, interface: str, channel: str):
    from armproto import config

    raw = None
    if interface == "udp_multicast":
        raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        raw.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
        raw.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton("127.0.0.1"))
        raw.bind(("127.0.0.1", 0))
    dest = (channel, int(config.bus().get("udp_port", 43113)))

    def send(fid: int, data: bytes) -> None:
        if fid == GARBAGE:
            raw.sendto(data, dest)
            return
        bus.send(can.Message(arbitration_id=fid & 0x1FFFFFFF, is_extended_id=bool(fid & EXT),
                             is_remote_frame=bool(fid & RTR), dlc=len(data) if fid & RTR else None,
                             data=None if fid & RTR else data))
    return send


def _show(frames) -> list:
    return [(hex(fid), data.hex(), (decode_fields(fid, data, NODE) or ("?",))[0]) for fid, data in frames]


def test_linux_and_m4_answer_every_frame_alike(launch, bus_spec, host_bus, bus_link):
    interface, channel, spec = bus_spec
    events = _odd_events(interface == "udp_multicast")

    from armproto import config
    from sim_bridge.plant import Plant

    armfw = launch("armfw", spec, "--lockstep")
    bus = host_bus()
    _, recv = bus_link(bus)
    with Plant(config.robot()) as plant:
        linux = m4.closed_loop(_sender(bus, interface, channel), recv, TICKS, NODE, events, plant)
    armfw.stop()
    assert m4.goal_reached(linux, NODE)

    launch("m4", spec, "--lockstep")
    bus2 = host_bus()
    _, recv2 = bus_link(bus2)
    image = m4.replay(_sender(bus2, interface, channel), recv2, linux, NODE)

    assert len(image) == len(linux) == TICKS
    for a, b in zip(linux, image):
        assert a.answered == b.answered, (f"tick {a.k}: armfw {_show(a.answered)} "
                                          f"vs the M4 image {_show(b.answered)}")
    names = {(decode_fields(fid, data, NODE) or ("?",))[0] for t in image for fid, data in t.answered}
    assert {"TORQUE_SETPOINT", "SETPOINT_TRACE", "FW_STATUS", "FW_COUNTERS", "GOAL_STATUS",
            "COMMAND_ACK"} <= names
    # the rejected frames were counted, alike (FW_COUNTERS page 1: bad_length, unknown_id, bad_format)
    page1 = [decode_fields(fid, data, NODE)[1] for t in image for fid, data in t.answered
             if (fid & ~NODE_MASK) == 0x0D0 and data[0] & 0x7 == 1]
    assert page1 and page1[-1]["FC_BAD_LENGTH"] == 1 and page1[-1]["FC_UNKNOWN_ID"] == 1
    assert page1[-1]["FC_BAD_FORMAT"] == (3 if interface == "udp_multicast" else 2)


def _random_traffic(ticks: int, seed: int) -> list[m4.Tick]:
    """Synthetic encoder frames (a slow sweep of every joint) and, on one tick
    in four, a host frame: random payloads of every host message (valid and
    invalid parameters, modes, goals, commands), and now and then an enable,
    a clear-fault, a reachable goal or a Cartesian line."""
    import math
    import random

    from armproto import codec as fastcodec
    from armproto.dbc import codes, db, encode

    rng = random.Random(seed)
    enc = fastcodec.for_message("ENCODER_FEEDBACK")
    enc_id = db().get_message_by_name("ENCODER_FEEDBACK").frame_id | NODE
    host = [m for m in db().messages if "HOST" in m.senders and m.name != "ESTOP"]
    cmd = codes("COMMAND", "CMD_CODE")
    out = []
    for k in range(ticks):
        sent = []
        if rng.random() < 0.25:
            r = rng.random()
            if r < 0.15:
                c = encode("COMMAND", NODE, CMD_CODE=cmd[rng.choice(["enable", "clear_fault"])],
                           CMD_SEQ=k % 256)
                sent.append((c.arbitration_id, bytes(c.data)))
            elif r < 0.3:
                g = encode("CART_GOAL", NODE, GOAL_X=round(rng.uniform(-2, 2), 3),
                           GOAL_Y=round(rng.uniform(-2, 2), 3), GOAL_Z=round(rng.uniform(0, 2.6), 3),
                           GOAL_ID=k % 200, GOAL_BRANCH=rng.randrange(3),
                           GOAL_LINE=rng.randrange(2), GOAL_MOVE_TIME=rng.choice([0, 0.5, 1.2]))
                sent.append((g.arbitration_id, bytes(g.data)))
            elif r < 0.45:
                ps = encode("PARAM_SET", NODE, PS_SEQ=k % 16, PS_JOINT=rng.randrange(4),
                            PS_PARAM=rng.randrange(12),
                            PS_VALUE=rng.choice([0.0, 1.0, 5.0, 40.0, 300.0, 2000.0]))
                sent.append((ps.arbitration_id, bytes(ps.data)))
            else:
                m = rng.choice(host)
                sent.append((m.frame_id | NODE, rng.randbytes(m.length)))
        q = [0.6 * math.sin(k / 150 + j) for j in range(3)]
        sent.append((enc_id, enc.encode({"ENC_TICK": k % 128, "ENC_Q0": q[0], "ENC_Q1": q[1],
                                         "ENC_Q2": q[2]})))
        out.append(m4.Tick(k, sent, []))
    return out


def test_random_host_traffic_is_answered_alike(launch, bus_spec, host_bus, bus_link):
    """Every host message with random contents between synthetic encoder
    frames, feed-forward on: the paths of the core a plant run does not take
    (rejections by value, streams, lines, faults and their clearing)."""
    interface, channel, spec = bus_spec
    options = ("--lockstep", "--feedforward")
    inputs = _random_traffic(1500, seed=11)

    armfw = launch("armfw", spec, *options)
    bus = host_bus()
    linux = m4.replay(_sender(bus, interface, channel), bus_link(bus)[1], inputs, NODE)
    armfw.stop()
    launch("m4", spec, *options)
    bus2 = host_bus()
    image = m4.replay(_sender(bus2, interface, channel), bus_link(bus2)[1], inputs, NODE)
    for a, b in zip(linux, image):
        assert a.answered == b.answered, (f"tick {a.k} after {_show(a.sent)}: armfw "
                                          f"{_show(a.answered)} vs the M4 image {_show(b.answered)}")
    names = [(decode_fields(fid, data, NODE) or ("?",))[0] for t in image for fid, data in t.answered]
    assert {"PARAM_ACK", "GOAL_STATUS", "COMMAND_ACK"} <= set(names)
