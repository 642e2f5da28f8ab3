"""A recording's manifest, and the check that a recording is whole.

`rerun rrd verify` reads a file's messages but passes a file with bytes
appended after its last message (what two writers on one path produced) and
cannot tell a recording that was cut short. So whoever closes a recording
writes `FILE.rrd.json` beside it: its size and SHA-256 at close, and what the
writer counted. `check(path)` compares all of that, runs `rerun rrd verify`,
and returns the problems in words (none: the recording is whole).
"""

from __future__ import annotations

import hashlib
import json
import subprocess
from pathlib import Path

from armproto import ArmhilError

from .trace_sinks import rerun_cli


def manifest_path(rrd: str | Path) -> Path:
    rrd = Path(rrd)
    return rrd.with_name(rrd.name + ".json")


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def write_manifest(rrd: str | Path, **counts) -> Path:
    """After the recording is flushed and closed: its size, digest and the
    writer's counts (samples, frames ...)."""
    rrd = Path(rrd)
    out = manifest_path(rrd)
    doc = {"file": rrd.name, "bytes": rrd.stat().st_size, "sha256": _digest(rrd), **counts}
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1) + "\n")
    tmp.replace(out)
    return out


def check(rrd: str | Path) -> list[str]:
    """Problems with a recording, in words; [] when it is whole."""
    rrd = Path(rrd)
    if not rrd.exists():
        raise ArmhilError(f"{rrd}: no such recording")
    rrd = rrd.resolve()            # .run/latest.rrd: the manifest is beside the file it points to
    problems = []
    m = manifest_path(rrd)
    if not m.exists():
        problems.append(f"no manifest {m.name}: the recording was never closed "
                        "(still being written, or its writer died)")
    else:
        try:
            doc = json.loads(m.read_text())
        except (OSError, ValueError) as e:
            doc = {}
            problems.append(f"{m.name} is unreadable: {e}")
        size = rrd.stat().st_size
        if doc and doc.get("bytes") != size:
            problems.append(f"size {size} bytes, {doc.get('bytes')} when it was closed "
                            + ("(bytes were appended: a second writer?)" if size > doc.get("bytes", 0)
                               else "(it was cut short)"))
        elif doc and doc.get("sha256") != _digest(rrd):
            problems.append("its content changed after it was closed (SHA-256 differs)")
    try:
        r = subprocess.run([rerun_cli(), "rrd", "verify", str(rrd)], capture_output=True,
                           text=True, timeout=300)
    except (OSError, subprocess.TimeoutExpired) as e:
        problems.append(f"rerun rrd verify could not run: {e}")
    else:
        if r.returncode != 0:
            tail = (r.stderr or r.stdout).strip().splitlines()[-1:] or ["(no output)"]
            problems.append(f"rerun rrd verify failed: {tail[0]}")
    return problems
