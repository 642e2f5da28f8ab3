"""Golden runs: a scenario's CAN log and the plant's truth kept in a folder,
and a later run compared with them.

    save(rec, "golden/estop-mid-move")             # can.log, truth.csv
    compare(rec, "golden/estop-mid-move", tol)     # None if equal, else the report

Bit for bit by default, since a rig run is deterministic; `tolerances` maps a
DBC signal name (or truth_q, truth_tip, truth_tau) to the largest difference
that still counts as equal. The CAN log part is armhil.candiff's (the first
divergence: tick, frame, signal, both values; each signal's largest
difference), the truth part the largest difference per column group.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from armhil.candiff import diff

from .record import LOG_NAME, TRUTH_NAME, Recording, RecordError

TRUTH_GROUPS = {"truth_q": "q", "truth_tip": "tip", "truth_tau": "tau"}


def save(rec: Recording, directory: str | Path) -> Path:
    d = Path(directory)
    rec.save(d)
    return d


def compare(rec: Recording, directory: str | Path, tolerances: dict | None = None) -> str | None:
    """None when the run equals the one kept in directory, else a report."""
    d = Path(directory)
    if not (d / LOG_NAME).exists():
        return f"no golden run in {d} (record one with --record {d.parent})"
    tol = dict(tolerances or {})
    try:
        gold = Recording.load(d, node=rec.node)
    except (RecordError, OSError) as e:
        return f"golden run {d}: {e}"
    out = []
    res = diff(gold.messages(), rec.messages(), {k: v for k, v in tol.items()
                                                 if k not in TRUTH_GROUPS})
    if not res.equal:
        out.append(f"CAN log differs from {d / LOG_NAME} (A: golden, B: this run):\n{res.report()}")
    a, b = gold.truth, rec.truth
    if (d / TRUTH_NAME).exists():
        if len(a) != len(b):
            out.append(f"truth: {len(a)} ticks in {d / TRUTH_NAME}, {len(b)} in this run")
        else:
            for key, attr in TRUTH_GROUPS.items():
                da = np.abs(getattr(a, attr) - getattr(b, attr))
                if da.size and float(da.max()) > tol.get(key, 0.0):
                    k = int(np.unravel_index(np.argmax(da), da.shape)[0])
                    out.append(f"truth {attr}: largest difference {float(da.max()):g} at tick "
                               f"{int(a.tick[k])} (golden {getattr(a, attr)[k].tolist()}, this run "
                               f"{getattr(b, attr)[k].tolist()})")
    return "\n".join(out) or None
