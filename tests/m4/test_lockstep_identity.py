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

from armhil import m4
from armproto.dbc import NODE_MASK, decode_fields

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

    armfw = launch("armfw", spec, "--lockstep")
    bus = host_bus()
    _, recv = bus_link(bus)
    linux = m4.closed_loop(_sender(bus, interface, channel), recv, TICKS, NODE, events)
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
