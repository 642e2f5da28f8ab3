"""Live: a Rerun gRPC sink (`rerun --save`) on the namespace's loopback gets the
series while the run goes on; the tracer keeps going when the sink goes away.

(The stack's own CONNECT= across the namespace boundary is the launcher's
part; this checks the tracer's side of it in one namespace.)"""

from __future__ import annotations

import os
import signal
import subprocess
import time

import numpy as np
import pytest

from armproto.bus import open_bus
from armproto.dbc import answer_filters
from armhil.canlog import Tap
from armhil.client import send_goal
from armhil.trace import Tracer
from armhil.trace_sinks import free_port, grpc_url, wait_listening
from helpers.trace import read_rrd, rerun_bin, series

pytestmark = pytest.mark.stack


def test_live_trace_reaches_a_grpc_sink_while_the_run_goes_on(make_stack, tmp_path):
    port = free_port()
    sink_file = tmp_path / "sink.rrd"
    sink = subprocess.Popen([rerun_bin(), "--save", str(sink_file), "--port", str(port),
                             "--bind", "127.0.0.1"], env=dict(os.environ, RERUN_APP_ONLY="true"),
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        wait_listening(port, sink)
        stack, _ = make_stack(lockstep=True)
        # the goals' bus reads answers only, as armctl goal does: left unread
        # for seconds while lockstep runs at full speed, an unfiltered socket
        # overflows and may lose a GOAL_STATUS
        bus = open_bus(stack.interface, stack.channel, can_filters=list(answer_filters()))
        tap_bus = open_bus(stack.interface, stack.channel)
        tracer = Tracer(tmp_path / "file.rrd", connect_url=grpc_url(port), node=stack.node)
        tap = Tap(tap_bus, [tracer])
        try:
            w = send_goal(bus, stack.node, (1.2, 0.5, 1.4), goal_id=1, wait=True, timeout_s=60)
            assert [e.status for e in w.events] == ["accepted", "reached"]
            time.sleep(1.0)                          # a few max_latency_s periods
            sent_before = tracer.written["measured"]
            sink.send_signal(signal.SIGTERM)         # the sink stops (and writes its file) ...
            assert sink.wait(timeout=20) is not None
            w = send_goal(bus, stack.node, (0.5, -1.0, 1.8), goal_id=2, wait=True, timeout_s=60)
            assert [e.status for e in w.events] == ["accepted", "reached"]
            # ... while the run goes on: frames still flow into the tracer
            # (once the SDK has given up on the severed sink)
            deadline = time.monotonic() + 60
            while tracer.written["measured"] <= sent_before + 500 and time.monotonic() < deadline:
                time.sleep(0.05)
            assert tracer.written["measured"] > sent_before + 500
        finally:
            tap.close()
            tap_bus.shutdown()
            bus.shutdown()
    finally:
        if sink.poll() is None:
            sink.kill()
            sink.wait()
    assert tracer.lost() == 0
    got, full = read_rrd(sink_file), read_rrd(tmp_path / "file.rrd")
    for kind in ("set_point", "measured", "torque"):
        t_sink, v_sink = series(got, f"/arm/joint_1/{kind}")
        t_full, v_full = series(full, f"/arm/joint_1/{kind}")
        # The sink holds the start of the run, as the file has it, and not its end.
        assert 500 < len(t_sink) < len(t_full)
        np.testing.assert_array_equal(t_sink, t_full[:len(t_sink)])
        np.testing.assert_array_equal(v_sink, v_full[:len(v_sink)])
    assert any("goal 1 reached" in t[0] for t in got["/events"]["TextLog:text"])
