"""Where a named stack keeps its files: one directory per `make run` name,
one session directory per start, nothing ever overwritten.

    .run/NAME/lock, netns.pid        held / written by scripts/armhil-ns
    .run/NAME/STAMP/                 one start of the stack:
        firmware.log, plant.log      the two processes' output
        armhil-NAME-STAMP.rrd        the recording (+ .json, see recording.py)
    .run/latest      -> NAME/STAMP   the newest session of any name
    .run/latest.rrd  -> its recording

NAME comes from RUN= (make) via $ARMHIL_RUN, default "default".
"""

from __future__ import annotations

import os
import re
import time
from dataclasses import dataclass
from pathlib import Path

from armproto import ROOT, ArmhilError

DEFAULT_RUN = "default"
_NAME = re.compile(r"^[A-Za-z0-9_-][A-Za-z0-9._-]*$")


def run_name(name: str | None = None) -> str:
    name = name or os.environ.get("ARMHIL_RUN") or DEFAULT_RUN
    if not _NAME.match(name):
        raise ArmhilError(f"run name {name!r} must be letters, digits, '.', '_' or '-' "
                          "(not starting with '.')")
    return name


def run_root() -> Path:
    return Path(os.environ.get("ARMHIL_RUN_ROOT") or ROOT / ".run")


@dataclass(frozen=True)
class Session:
    name: str
    stamp: str
    dir: Path

    @property
    def recording(self) -> Path:
        return self.dir / f"armhil-{self.name}-{self.stamp}.rrd"

    def log(self, process: str) -> Path:
        return self.dir / f"{process}.log"


def new_session(name: str | None = None) -> Session:
    """A fresh session directory for the named stack (a timestamp; -2, -3 ...
    should two start within one second)."""
    name = run_name(name)
    base = run_root() / name
    base.mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    for k in range(1, 1000):
        s = stamp if k == 1 else f"{stamp}-{k}"
        try:
            (base / s).mkdir()
        except FileExistsError:
            continue
        return Session(name, s, base / s)
    raise ArmhilError(f"cannot make a session directory under {base}")


def point_latest(session: Session, recording: Path | None) -> None:
    """.run/latest -> the session, .run/latest.rrd -> its recording (relative
    links, replaced atomically)."""
    root = run_root()
    links = {root / "latest": session.dir}
    if recording is not None:
        links[root / "latest.rrd"] = recording
    for link, target in links.items():
        tmp = link.with_name(f".{link.name}.{os.getpid()}")
        try:
            rel = os.path.relpath(target.resolve(), root.resolve())
        except ValueError:
            rel = str(target.resolve())
        tmp.unlink(missing_ok=True)
        tmp.symlink_to(rel)
        os.replace(tmp, link)
