"""The Rerun stream out of the private network namespace, and nothing else.

Where there is no vcan0 the stack runs in a network namespace whose only
interface is its own loopback, so a viewer on the user's 127.0.0.1 is out of
reach: neither side can open a TCP connection to the other. A Unix socket is
a file, and files are the same in every network namespace. So:

    outside (the user's namespace)          inside (the stack's namespace)
    viewer on 127.0.0.1:G  <-TCP-  relay  <-unix socket-  relay  <-TCP-  tracer
                                   (this module's main)   (InsideRelay)   127.0.0.1:P

The outside half is started before the namespace is entered (by
scripts/armhil-ns for `make run VIEWER=/CONNECT=`, by armctl before it joins
a running stack), and can start the viewer itself (`--viewer web|spawn`) so
that the web viewer is served on the user's loopback. The inside half is a
thread of the tracing process: `rerun_sinks()` turns VIEWER/CONNECT into a
CONNECT to it when $ARMHIL_RERUN_BRIDGE names the socket. The bus's frames
never use this path; only the Rerun gRPC stream does, and only to loopback.

Plain sockets and the standard library, not a relay tool: the relay must be
there wherever armhil runs (socat is not on every machine), and the whole
job is two copy loops.

    python -m armhil.nsbridge --unix PATH [--connect URL] [--viewer auto|none|web|spawn]
                              [--grpc-port G] [--web-port W]

With nothing to bridge (no CONNECT, and no viewer: `auto` is spawn where a
display exists, else none) it exits 0 at once without making the socket.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import signal
import socket
import sys
import threading
import time
import urllib.parse
from pathlib import Path

from armproto import ArmhilError

BRIDGE_ENV = "ARMHIL_RERUN_BRIDGE"


def _pump(src: socket.socket, dst: socket.socket) -> None:
    try:
        while data := src.recv(65536):
            dst.sendall(data)
    except OSError:
        pass
    finally:
        for s in (src, dst):
            try:
                s.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass


def _splice(a: socket.socket, b: socket.socket) -> None:
    """Copy both ways until either side closes; then close both."""
    t = threading.Thread(target=_pump, args=(b, a), daemon=True)
    t.start()
    _pump(a, b)
    t.join()
    a.close()
    b.close()


def _serve(listener: socket.socket, connect) -> None:
    while True:
        try:
            conn, _ = listener.accept()
        except OSError:
            return
        try:
            peer = connect()
        except OSError:
            conn.close()
            continue
        threading.Thread(target=_splice, args=(conn, peer), daemon=True).start()


class InsideRelay:
    """Inside the namespace: 127.0.0.1:port -> the Unix socket of the outside half."""

    def __init__(self, unix_path: str | Path):
        self.unix_path = str(unix_path)
        if not os.path.exists(self.unix_path):
            raise ArmhilError(f"the Rerun bridge {self.unix_path} is not there (did the outside "
                              "half of armhil.nsbridge start?)")
        self.listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.listener.bind(("127.0.0.1", 0))
        self.listener.listen(16)
        self.port = self.listener.getsockname()[1]

        def connect():
            s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            s.connect(self.unix_path)
            return s

        threading.Thread(target=_serve, args=(self.listener, connect), daemon=True).start()

    @property
    def url(self) -> str:
        return f"rerun+http://127.0.0.1:{self.port}/proxy"


def rerun_sinks(viewer: str, connect_url: str | None) -> tuple[str, str | None]:
    """(viewer, connect_url) for the tracer of this process: as given, or,
    inside a namespace with a bridge, a CONNECT through the bridge (whose
    outside half serves the viewer or reaches the URL)."""
    path = os.environ.get(BRIDGE_ENV)
    if not path or (viewer in (None, "none") and not connect_url):
        return viewer or "none", connect_url
    return "none", InsideRelay(path).url


def socket_path(run_dir: str | Path) -> Path:
    """The bridge's Unix socket for a run directory (a short path under /tmp
    when the run directory's would exceed the 107 bytes a socket path may have)."""
    p = Path(run_dir).resolve() / "rerun.sock"
    if len(str(p).encode()) <= 100:
        return p
    import hashlib
    return Path("/tmp") / f"armhil-rerun-{hashlib.sha1(str(p).encode()).hexdigest()[:12]}.sock"


def start_outside(unix_path: str | Path, viewer: str = "none", connect_url: str | None = None,
                  grpc_port: int | None = None, web_port: int | None = None,
                  wait_s: float = 30.0):
    """The outside half as a child process (it dies with this process, or with
    whatever this process execs into); returns it once its socket is there."""
    import subprocess

    unix_path = Path(unix_path)
    unix_path.unlink(missing_ok=True)
    cmd = [sys.executable, "-m", "armhil.nsbridge", "--unix", str(unix_path),
           "--viewer", viewer or "none"]
    if connect_url:
        cmd += ["--connect", connect_url]
    for flag, v in (("--grpc-port", grpc_port), ("--web-port", web_port)):
        if v:
            cmd += [flag, str(v)]
    p = subprocess.Popen(cmd, stdin=subprocess.DEVNULL)
    deadline = time.monotonic() + wait_s
    while not unix_path.exists():
        if p.poll() is not None:
            if p.returncode == 0:
                return None                   # nothing to bridge
            raise ArmhilError(f"the Rerun bridge exited with code {p.returncode}")
        if time.monotonic() > deadline:
            p.kill()
            raise ArmhilError(f"the Rerun bridge did not start within {wait_s:g} s")
        time.sleep(0.05)
    return p


def main(argv=None) -> int:
    from .trace_sinks import DEFAULT_GRPC_PORT, DEFAULT_WEB_PORT, SinkPlan, check_connect_url

    ap = argparse.ArgumentParser(prog="python -m armhil.nsbridge", description=__doc__.split("\n\n")[0])
    ap.add_argument("--unix", required=True, help="the Unix socket to listen on")
    ap.add_argument("--connect", help="a Rerun gRPC URL on this machine's loopback")
    ap.add_argument("--viewer", choices=("auto", "none", "web", "spawn"), default="none",
                    help="start this viewer here and relay to it (auto: spawn where a display exists)")
    ap.add_argument("--grpc-port", type=int, default=DEFAULT_GRPC_PORT)
    ap.add_argument("--web-port", type=int, default=DEFAULT_WEB_PORT)
    a = ap.parse_args(argv)
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM)          # PR_SET_PDEATHSIG: end with the stack
    except OSError:
        pass
    from .trace_sinks import default_viewer

    viewer = default_viewer() if a.viewer == "auto" else a.viewer
    if viewer == "none" and not a.connect:
        return 0
    plan = None
    try:
        if viewer != "none":
            plan = SinkPlan(viewer=viewer, grpc_port=a.grpc_port, web_port=a.web_port)
            plan.start_viewer()
            host, port = "127.0.0.1", a.grpc_port
            print(f"armhil: Rerun {viewer} viewer: {plan.url}", file=sys.stderr, flush=True)
        else:
            u = urllib.parse.urlparse(check_connect_url(a.connect))
            host, port = u.hostname, u.port or DEFAULT_GRPC_PORT
    except ArmhilError as e:
        print(f"armhil: Rerun bridge: {e}", file=sys.stderr)
        return 2
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    Path(a.unix).unlink(missing_ok=True)
    listener.bind(a.unix)
    listener.listen(16)
    threading.Thread(target=_serve, args=(listener, lambda: socket.create_connection((host, port))),
                     daemon=True).start()
    try:
        while not stop.wait(0.5):
            pass
    finally:
        listener.close()
        Path(a.unix).unlink(missing_ok=True)
        if plan is not None:
            plan.stop_viewer()
    return 0


if __name__ == "__main__":
    sys.exit(main())
