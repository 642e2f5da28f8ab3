"""A long `armctl run`, driven and watched from outside: what make bench's
rss row (bench/host_rss.py) and make soak-long (bench/soak_long.py) share.

    with LongRun(logs, rtf=8, extra=["--max-bag-duration", "600"]) as run:
        while run.sim_s() < 3600:
            run.sample()                 # VmRSS of every process, from /proc/PID/status
            ...                          # run.goal(xyz), run.set_gain(...), run.estop(), ...
            time.sleep(1)
    run.summary                          # armctl run's closing line, parsed

Everything is measured from outside the processes, as a user's `ps` sees
them: RSS from /proc/PID/status (VmRSS), the simulated clock from the
`[t=... s]` stamps armctl run prints with every event, the recording from
its manifest, the host's socket drops from /proc/PID/net/udp. Commands go
onto the bus as frames (fire and forget, no reader in this process: a
Python reader of every frame at these rates would take a core from the
stack); what they did is read back from armctl run's own lines.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ARMCTL = ROOT / ".venv" / "bin" / "armctl"
STAMP = re.compile(r"^\[t=\s*([0-9.]+) s\]")


def rss_kb(pid: int) -> int | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    return None


def children_of(pid: int) -> list[int]:
    try:
        return [int(x) for x in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def role(pid: int) -> str:
    """firmware, plant, tracer (a segment's trace worker) or '' for a child of armctl run."""
    try:
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return ""
    words = [w.decode(errors="replace") for w in cmd if w]
    if any("sim_bridge" in w for w in words):
        return "plant"
    if any("armhil.trace_worker" in w for w in words):
        return "tracer"
    if words and (words[0].endswith("armfw") or "armhil.m4" in words):
        return "firmware"
    return ""


def socket_drops(pid: int) -> int | None:
    """Datagrams the kernel dropped for pid's UDP sockets (the drops column of
    /proc/PID/net/udp, its network namespace's table)."""
    try:
        inodes = set()
        for fd in Path(f"/proc/{pid}/fd").iterdir():
            try:
                t = os.readlink(fd)
            except OSError:
                continue
            if t.startswith("socket:["):
                inodes.add(t[8:-1])
        total = 0
        for line in Path(f"/proc/{pid}/net/udp").read_text().splitlines()[1:]:
            f = line.split()
            if len(f) >= 13 and f[9] in inodes:
                total += int(f[-1])
        return total
    except OSError:
        return None


def slope(points: list[tuple[float, float]]) -> float | None:
    """Least-squares slope of y over x."""
    if len(points) < 3:
        return None
    n = len(points)
    mx = sum(x for x, _ in points) / n
    my = sum(y for _, y in points) / n
    var = sum((x - mx) ** 2 for x, _ in points)
    if var == 0:
        return None
    return sum((x - mx) * (y - my) for x, y in points) / var


def growth(samples: list[tuple[float, int]], skip_s: float = 0.0) -> dict:
    """RSS growth of one process over simulated time: samples (sim s, kB).
    Three readings, so a reader can see what the figure rests on:
    slope_kb_per_h  least squares through every sample after skip_s
    trough_kb_per_h least squares through the lowest sample of each of ten
                    windows (a flush's buffer comes and goes: the troughs are what stays)
    net_kb_per_h    median of the last tenth minus median of the first tenth (after skip_s)"""
    kept = [(t, r) for t, r in samples if t >= skip_s]
    out = {"samples": len(samples), "first_kb": samples[0][1] if samples else None,
           "last_kb": samples[-1][1] if samples else None,
           "max_kb": max((r for _, r in samples), default=None),
           "min_kb": min((r for _, r in samples), default=None)}
    if len(kept) < 10 or kept[-1][0] - kept[0][0] <= 0:
        return out
    span_h = (kept[-1][0] - kept[0][0]) / 3600
    s = slope([(t / 3600, r) for t, r in kept])
    w = max(1, len(kept) // 10)
    troughs = [min(kept[k:k + w], key=lambda x: x[1]) for k in range(0, len(kept), w)]
    st = slope([(t / 3600, r) for t, r in troughs])
    tenth = max(1, len(kept) // 10)

    def med(xs):
        xs = sorted(r for _, r in xs)
        return xs[len(xs) // 2]

    out.update(span_sim_h=round(span_h, 3), skip_sim_s=skip_s,
               slope_kb_per_h=None if s is None else round(s),
               trough_kb_per_h=None if st is None else round(st),
               net_kb_per_h=round((med(kept[-tenth:]) - med(kept[:tenth])) / span_h))
    return out


class LongRun:
    """armctl run in a process of its own (this process must be inside the
    stack's namespace: scripts/armhil-ns run -- ...), and its bus for commands."""

    def __init__(self, logs: Path, *, rtf: float, extra: list[str] = (), name: str = "longrun",
                 canlog: bool = False):
        self.logs = Path(logs)
        self.logs.mkdir(parents=True, exist_ok=True)
        self.rtf = rtf
        stamp = time.strftime("%Y%m%d-%H%M%S")
        self.rrd = self.logs / f"run-{stamp}-{os.getpid()}.rrd"
        self.canlog = self.logs / f"run-{stamp}-{os.getpid()}.blf" if canlog else None
        self.env = dict(os.environ, ARMHIL_RUN_ROOT=str(self.logs / "runs"))
        self.argv = [str(ARMCTL), "run", "--run", name, "--rtf", repr(rtf), "--viewer", "none",
                     "--rrd", str(self.rrd), *(["--canlog", str(self.canlog)] if self.canlog else []),
                     *extra]
        self.out_path = self.logs / f"armctl-run-{stamp}.out"
        self.proc = None
        self.bus = None
        self.pids: dict[int, str] = {}
        self.samples: dict[str, list] = {"host": [], "firmware": [], "plant": [], "tracer": []}
        self.tracer_peaks: dict[int, int] = {}
        self._out_pos = 0
        self._lines: list[str] = []
        self._unread: list[str] = []      # lines wait_line() has not looked at yet
        self._sim = 0.0
        self.t0 = None
        self.summary: dict = {}
        self.node = 1
        self.drops_last: int | None = None

    # ---- start / stop ---------------------------------------------------

    def __enter__(self) -> "LongRun":
        from armproto import config
        from armproto.bus import open_bus

        self.node = int(config.bus().get("node", 1))
        with open(self.out_path, "w") as out:
            self.proc = subprocess.Popen(self.argv, stdout=out, stderr=subprocess.STDOUT, env=self.env,
                                         cwd=ROOT)
        deadline = time.monotonic() + 180
        while "armhil: running" not in self.output():
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError("armctl run did not start: " + self.output()[-800:])
            time.sleep(0.2)
        self.bus = open_bus()
        self.t0 = time.monotonic()
        self._find()
        return self

    def __exit__(self, *exc):
        self.stop()
        return False

    def stop(self) -> str:
        if self.bus is not None:
            self.bus.shutdown()
            self.bus = None
        # the drops as the run ends, or as last sampled when it ended on its own
        self.drops_at_end = self.drops_last
        if self.proc is not None and self.proc.poll() is None:
            self.drops_at_end = socket_drops(self.proc.pid)
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=300)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        text = self.output()
        m = re.search(r"stopped after ([0-9.]+) s simulated in ([0-9.]+) s \((.*?)\); faults: ([^;]*);", text)
        if m:
            self.summary = {"sim_s": float(m[1]), "wall_s": float(m[2]), "rtf_words": m[3],
                            "faults": m[4].strip()}
        m = re.search(r"recording \S+ \((\d+) samples in (\d+) segment\(s\)(.*?), (\d+) trace frames lost", text)
        if m:
            self.summary.update(samples=int(m[1]), segments=int(m[2]), lost=int(m[4]),
                                failed="FAILED" in m[3])
        self.summary["exit"] = self.proc.returncode if self.proc else None
        return text

    # ---- watching -------------------------------------------------------

    def output(self) -> str:
        return self.out_path.read_text() if self.out_path.exists() else ""

    def new_lines(self) -> list[str]:
        """armctl run's lines since the last call (the simulated clock follows their stamps)."""
        with open(self.out_path, "rb") as f:
            f.seek(self._out_pos)
            chunk = f.read()
        cut = chunk.rfind(b"\n") + 1
        self._out_pos += cut
        lines = chunk[:cut].decode(errors="replace").splitlines()
        for line in lines:
            m = STAMP.match(line)
            if m:
                self._sim = max(self._sim, float(m[1]))
        self._lines += lines
        self._unread += lines
        return lines

    def sim_s(self) -> float:
        """Simulated time as armctl run last stamped it (its events: a goal every few seconds)."""
        self.new_lines()
        return self._sim

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def _find(self) -> None:
        self.pids = {self.proc.pid: "host"}
        for c in children_of(self.proc.pid):
            r = role(c)
            if r:
                self.pids[c] = r

    def sample(self) -> None:
        """Every process's VmRSS now, at the current simulated time."""
        self._find()
        t = self.sim_s()
        for pid, who in self.pids.items():
            r = rss_kb(pid)
            if r is None:
                continue
            if who == "tracer":
                self.tracer_peaks[pid] = max(self.tracer_peaks.get(pid, 0), r)
            self.samples[who].append((t, r))
        if self.alive():          # kept: armctl run may end before stop() reads it
            self.drops_last = socket_drops(self.proc.pid)

    def manifest(self, which: str = "rrd") -> dict | None:
        path = (self.rrd if which == "rrd" else self.canlog)
        try:
            return json.loads((path / "manifest.json").read_text())
        except (OSError, ValueError, TypeError):
            return None

    def disk_bytes(self) -> int:
        total = 0
        for d in (self.rrd, self.canlog):
            if d is not None and d.is_dir():
                total += sum(f.stat().st_size for f in d.iterdir())
        return total

    # ---- commands (frames onto the bus; armctl run's lines tell what they did) ----

    def send(self, name: str, **sig) -> None:
        from armproto.dbc import encode

        self.bus.send(encode(name, self.node, **sig))

    def goal(self, goal_id: int, xyz) -> None:
        from armhil.client import goal_frame

        self.bus.send(goal_frame(self.node, goal_id, xyz))

    def set_param(self, joint: int, name: str, value: float, seq: int = 0) -> None:
        from armhil.client import PARAMS, param_value_q16

        raw = param_value_q16(name, value)
        self.send("PARAM_SET", PS_SEQ=seq & 0xFF, PS_JOINT=joint, PS_PARAM=PARAMS[name],
                  PS_VALUE=raw / 65536)

    def estop(self) -> None:
        self.send("ESTOP", ESTOP_REQUEST=1)

    def command(self, command: str, seq: int = 0) -> None:
        from armhil.client import COMMANDS

        self.send("COMMAND", CMD_CODE=COMMANDS[command], CMD_SEQ=seq & 0xFF)

    def wait_line(self, pattern: str, wall_s: float) -> str | None:
        """The first line of armctl run's matching pattern (a regex) among
        those no earlier wait_line() looked at, waiting up to wall_s for it."""
        rx = re.compile(pattern)
        deadline = time.monotonic() + wall_s
        while True:
            self.new_lines()
            while self._unread:
                line = self._unread.pop(0)
                if rx.search(line):
                    return line
            if time.monotonic() >= deadline or not self.alive():
                return None
            time.sleep(0.05)
