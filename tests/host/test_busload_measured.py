"""armhil.busload.measure on a lockstep stack's frames (firmware and plant
as processes, PLANT_STATUS included): 0.5x..1.0x the computed worst case,
every cyclic message at the DBC's rate, each frame within its exact worst
case.

The rates a stack sends at are a property of simulated time: the frames of a
lockstep run, stamped with the simulated time of the tick they belong to,
must measure exactly the DBC's rates, however fast or slow the machine ran
them. A replay of those frames feeds armhil.busload.measure unchanged."""

from __future__ import annotations

import pytest

from armhil.busload import (computed_load, config_cycle_times, exact_worst_case_bits, format_table,
                            measure, worst_case_bits)
from armproto import config
from armproto.dbc import decode
from helpers.bus import WAIT_S

pytestmark = pytest.mark.stack


class SimTimeReplay:
    """Recorded frames with simulated-time stamps, as a bus to measure() on;
    `clock` is the simulated time of the last frame handed out."""

    def __init__(self, messages, start: float):
        self.messages, self.i, self.now = [m for m in messages if m.timestamp >= start], 0, start

    def recv(self, timeout=None):
        if self.i >= len(self.messages):
            self.now += 1.0                 # the recording is over: let the window close
            return None
        msg = self.messages[self.i]
        self.i += 1
        self.now = msg.timestamp
        return msg

    def clock(self):
        return self.now


def record_sim_time(bus, node, ticks: int):
    """Every frame on the bus for `ticks` encoder ticks, stamped with the
    simulated time of the latest encoder tick (1 ms a tick)."""
    from armproto.ticks import DT_S, TickClock

    clock, out = TickClock(), []
    while clock.step is None or clock.step < ticks:
        msg = bus.recv(timeout=WAIT_S)
        assert msg is not None, "the stack went silent"
        d = decode(msg, node)
        if d and d[0] == "ENCODER_FEEDBACK":
            clock.on_encoder(int(d[1]["ENC_TICK"]))
        if clock.step is None:
            continue
        msg.timestamp = 1.0 + clock.step * DT_S
        out.append(msg)
    return out


def check_measured(measured: dict, computed_percent: float):
    rates = {m["name"]: m["rate_hz"] for m in measured["messages"]}
    ratio = measured["total"]["percent"] / computed_percent
    # the worst case is a bound, real payloads stuff less: 0.5x..1.0x
    assert 0.5 <= ratio <= 1.0, f"measured {measured['total']['percent']} % vs computed {computed_percent} %"
    for name, hz in config_cycle_times(config.rates()).items():
        want = 1000.0 / hz
        assert rates.get(name, 0) == pytest.approx(want, rel=0.02, abs=1.0), \
            f"{name} at {rates.get(name)} frames per simulated second, expected {want:g}"


def test_measured_load_per_simulated_second(lockstep_stack):
    stack, bus = lockstep_stack
    frames = record_sim_time(bus, stack.node, 2600)
    replay = SimTimeReplay(frames, start=1.3)      # 2 s of simulated time, away from the start
    load = measure(replay, 2.0, node=stack.node, clock=replay.clock)
    print(format_table(load))
    check_measured(load.as_dict(), computed_load(node=stack.node).percent)
    for row in load.rows:
        assert row.bits_max <= exact_worst_case_bits(row.frame_id, row.length) <= worst_case_bits(row.length)
