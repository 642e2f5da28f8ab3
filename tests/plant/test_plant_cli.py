"""`python -m sim_bridge` (armhil-plant) as a process on the isolated bus."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from armproto import netguard
from helpers.plant_fakes import FakeFirmware, netns_isolated

pytestmark = pytest.mark.stack


def plant_cmd(bus_factory, *extra):
    cmd = [sys.executable, "-m", "sim_bridge", "-i", bus_factory.interface, "-c", bus_factory.channel]
    if bus_factory.interface == "udp_multicast":
        cmd += ["--port", str(bus_factory.port)]
        # armproto.bus reads /sys/class/net, which in `unshare --net` can still show
        # the host's interfaces; pass the override only once isolation is verified.
        if netguard.interfaces_up_not_loopback() and netns_isolated():
            cmd.append("--allow-real-network")
    return cmd + list(extra)


def test_cli_lockstep_duration(bus_factory, tmp_path):
    stats_path = tmp_path / "stats.json"
    with FakeFirmware(bus_factory()) as fw:
        r = subprocess.run(plant_cmd(bus_factory, "--lockstep", "--duration", "0.5", "--payload", "30",
                                     "--home", "0", "0.5", "-1", "--stats-json", str(stats_path)),
                           capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert len(lines) == 1 and lines[0].startswith("armhil-plant: mode=lockstep")
    assert "payload=30kg" in lines[0]
    stats = json.loads(stats_path.read_text())
    assert stats["ticks"] == 500 and stats["stale_torque"] == 0
    assert fw.encoders[0][1] == pytest.approx((0.0, 0.5, -1.0), abs=2 ** -16)


def test_cli_fault_flags_reach_the_bridge(bus_factory, tmp_path):
    stats_path = tmp_path / "stats.json"
    with FakeFirmware(bus_factory()) as fw:
        r = subprocess.run(plant_cmd(bus_factory, "--lockstep", "--duration", "0.3", "--restart-at", "0.1:0.05",
                                     "--stall", "2:0.0:0.3", "--stats-json", str(stats_path)),
                           capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    assert r.stdout.rstrip().endswith("faults=on")
    f = json.loads(stats_path.read_text())["extra"]["faults"]
    assert f["restarts"] == 1 and f["stall_ticks"] == 300
    assert len({round(q[2], 6) for _, q in fw.encoders}) == 1   # joint 2 never moved


def test_cli_realtime_stops_cleanly_on_sigterm(bus_factory):
    with FakeFirmware(bus_factory()):
        proc = subprocess.Popen(plant_cmd(bus_factory), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
        try:
            banner = proc.stdout.readline()
            assert banner.startswith("armhil-plant: mode=realtime"), banner + proc.stderr.read()
            time.sleep(0.5)
            proc.send_signal(signal.SIGTERM)
            out, err = proc.communicate(timeout=5)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == 0, err
    assert "stopped after" in err


def test_ready_fd_says_ready_once_on_the_bus(bus_factory):
    """A launcher waits on --ready-fd (armhil.launch.Stack.start): the plant
    writes "ready\\n" once built and on the bus, before its first tick."""
    r, w = os.pipe()
    with FakeFirmware(bus_factory()):
        proc = subprocess.run(plant_cmd(bus_factory, "--lockstep", "--duration", "0.05",
                                        "--ready-fd", str(w)),
                              capture_output=True, text=True, timeout=60, pass_fds=(w,))
    os.close(w)
    with os.fdopen(r, "rb") as f:
        said = f.read()
    assert proc.returncode == 0, proc.stderr
    assert said == b"ready\n"


def test_ready_fd_stays_silent_when_the_plant_cannot_start(bus_factory):
    r, w = os.pipe()
    proc = subprocess.run(plant_cmd(bus_factory, "--node", "99", "--ready-fd", str(w)),
                          capture_output=True, text=True, timeout=60, pass_fds=(w,))
    os.close(w)
    with os.fdopen(r, "rb") as f:
        said = f.read()
    assert proc.returncode == 2 and said == b"", (proc.returncode, said)


@pytest.mark.parametrize("args, needle", [(["--node", "99"], "node"),
                                          (["--duration", "-1"], "duration"),
                                          (["--gui"], "DISPLAY"),
                                          (["--drop", "2"], "drop"),
                                          (["--stall", "4:0:1"], "stall"),
                                          (["--delay", "0.1"], "--delay"),
                                          (["--lockstep", "--stop-encoder", "0.1:0.2"], "real-time")])
def test_cli_errors_are_one_line(bus_factory, args, needle):
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    r = subprocess.run(plant_cmd(bus_factory, *args), capture_output=True, text=True, timeout=30, env=env)
    assert r.returncode == 2
    err = [ln for ln in r.stderr.splitlines() if not ln.startswith("pybullet build time")]
    assert len(err) == 1 and err[0].startswith("armhil-plant: error:") and needle in err[0], r.stderr
