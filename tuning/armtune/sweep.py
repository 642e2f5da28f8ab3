"""armctl sweep: trials over a grid, as CSV/JSON rows, a PNG plot and a Rerun
recording of each metric against the swept parameter.

--set NAME=V1,V2,... (repeatable; the grid is their product, in the order
given). Names:
  payload          end-effector mass of the plant, kg
  model_payload    the mass the firmware's model assumes (gravity and
                   feed-forward), kg; default: the plant's payload
  gains            a preset (configs/gains/NAME.toml or a path)
  p0 p1 p2 i0 .. d2 i_clamp0 .. i_clamp2
                   one gain of one joint, over the preset's
  l0 l1 l2         a link length, m (plant and firmware alike)
  encoder_noise    standard deviation of the encoder's Gaussian noise, rad
  loss             probability that a torque frame is lost on its way to the
                   plant (lockstep resends; the physics does not change)
  gravity_comp     0 or 1 (default 1)
  feedforward      0 or 1 (default 0)
  seed             seed of the noise and the losses
Every trial: a step of each joint (0.2 rad from home) and the demo path.
"""

from __future__ import annotations

import csv
import itertools
import math
from pathlib import Path

from armproto import ArmhilError, config

from .trial import GAIN_NAMES, demo_goals, gains_of, make_spec, path_move, step_move

NUMERIC = {"payload", "model_payload", "l0", "l1", "l2", "encoder_noise", "loss", "seed",
           "gravity_comp", "feedforward",
           *(f"{g}{j}" for g in GAIN_NAMES for j in range(3))}
NAMES = NUMERIC | {"gains"}
METRICS = ("rise_s", "overshoot_pct", "settling_s", "sse_mrad")
#: Rerun timelines are integers: each numeric parameter in a unit that keeps it whole.
TIMELINE_UNITS = {"payload": ("payload_g", 1e3), "model_payload": ("model_payload_g", 1e3),
                  "l0": ("l0_mm", 1e3), "l1": ("l1_mm", 1e3), "l2": ("l2_mm", 1e3),
                  "encoder_noise": ("encoder_noise_nrad", 1e9), "loss": ("loss_ppm", 1e6)}


def columns() -> list[str]:
    cols = ["status", "reason"]
    for j in range(3):
        cols += [f"{m}_{j}" for m in METRICS]
    return cols + ["path_error_mm"]


def parse_sets(sets: list[str] | None) -> list[tuple[str, list]]:
    """[(name, [values...])] from --set NAME=V1,V2 (ArmhilError on bad input)."""
    if not sets:
        raise ArmhilError("nothing to sweep: give --set NAME=V1,V2,... (e.g. --set payload=0,10,20,30)")
    grid = []
    for s in sets:
        name, eq, values = s.partition("=")
        name = name.strip()
        if not eq or not values.strip():
            raise ArmhilError(f"--set {s!r}: expected NAME=V1,V2,...")
        if name not in NAMES:
            raise ArmhilError(f"--set {s!r}: unknown parameter {name!r} (have: {', '.join(sorted(NAMES))})")
        if name in (n for n, _ in grid):
            raise ArmhilError(f"--set {name} given twice")
        vals = [v.strip() for v in values.split(",") if v.strip()]
        if name == "gains":
            for v in vals:
                config.gains(v)
        else:
            try:
                vals = [float(v) for v in vals]
            except ValueError:
                raise ArmhilError(f"--set {s!r}: {name} takes numbers") from None
            if not all(math.isfinite(v) for v in vals):
                raise ArmhilError(f"--set {s!r}: values must be finite")
            if name in ("gravity_comp", "feedforward") and not set(vals) <= {0.0, 1.0}:
                raise ArmhilError(f"--set {s!r}: {name} is 0 or 1")
            if name == "seed":
                vals = [int(v) for v in vals]
        grid.append((name, vals))
    return grid


def points(grid) -> list[dict]:
    names = [n for n, _ in grid]
    return [dict(zip(names, combo)) for combo in itertools.product(*(v for _, v in grid))]


def specs_for(grid, *, gains: str = "default", path: bool = True, amplitude: float = 0.2,
              window_s: float = 3.0, goals: str | None = None) -> list[dict]:
    goal_list = demo_goals(goals) if path else []
    base_links = config.robot()["geometry"]["links_m"]
    out = []
    for pt in points(grid):
        g = gains_of(pt.get("gains", gains))
        for k in GAIN_NAMES:
            for j in range(3):
                if f"{k}{j}" in pt:
                    g[k][j] = float(pt[f"{k}{j}"])
        links = [float(pt.get(f"l{j}", base_links[j])) for j in range(3)]
        gc = bool(pt.get("gravity_comp", 1))
        ff = bool(pt.get("feedforward", 0))
        moves = [step_move(j, amplitude, gravity_comp=gc, feedforward=ff, window_s=window_s) for j in range(3)]
        if path:
            moves.append(path_move(goal_list, gravity_comp=gc, feedforward=ff))
        out.append(make_spec(g, moves, payload_kg=pt.get("payload"), model_payload_kg=pt.get("model_payload"),
                             links_m=links if any(f"l{j}" in pt for j in range(3)) else None,
                             encoder_noise_rad=float(pt.get("encoder_noise", 0.0)),
                             loss=float(pt.get("loss", 0.0)), seed=int(pt.get("seed", 0)),
                             label=", ".join(f"{k}={v}" for k, v in pt.items())))
    return out


def rows_for(grid, results: list[dict]) -> list[dict]:
    """One row per trial: the swept values, status, reason, metrics (None: never happened)."""
    rows = []
    for pt, r in zip(points(grid), results):
        row = dict(pt)
        row["status"], row["reason"] = r["status"], r["reason"]
        steps = {m["joint"]: m for m in r["moves"] if m["kind"] == "step"}
        for j in range(3):
            for k in METRICS:
                row[f"{k}_{j}"] = steps.get(j, {}).get(k)
        paths = [m for m in r["moves"] if m["kind"] == "path"]
        row["path_error_mm"] = paths[0].get("path_error_mm") if paths else None
        rows.append(row)
    return rows


def write_csv(path: Path, grid, rows: list[dict]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    cols = [n for n, _ in grid] + columns()
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in rows:
            w.writerow(["" if r.get(c) is None else r[c] for c in cols])


def _axes(grid):
    """(x parameter, the others) for the plot: the first numeric swept
    parameter with more than one value is the x axis."""
    for name, vals in grid:
        if name in NUMERIC and len(vals) > 1:
            return name, [n for n, _ in grid if n != name]
    return grid[0][0], [n for n, _ in grid[1:]]


def _series(rows, others):
    out: dict[str, list[dict]] = {}
    for r in rows:
        key = ", ".join(f"{k}={r[k]}" for k in others) or "all"
        out.setdefault(key, []).append(r)
    return out


UNITS = {"payload": "kg", "model_payload": "kg", "l0": "m", "l1": "m", "l2": "m", "encoder_noise": "rad",
         "loss": "probability per frame"}


def _xlabel(x: str) -> str:
    return f"{x} [{UNITS[x]}]" if x in UNITS else x


def plot(path: Path, grid, rows: list[dict]) -> None:
    """Settling time, overshoot and steady-state error per joint and the demo
    path's worst error against the swept parameter; failed trials as x marks."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x, others = _axes(grid)
    numeric_x = x in NUMERIC
    panels = [("settling_s", "settling time (2 %) [s]"), ("overshoot_pct", "overshoot [%]"),
              ("sse_mrad", "steady-state error [mrad]")]
    fig, axs = plt.subplots(2, 2, figsize=(11, 8), constrained_layout=True)
    series = _series(rows, others)
    for (key, label), ax in zip(panels, axs.flat):
        for name, rs in series.items():
            xs = [r[x] if numeric_x else k for k, r in enumerate(rs)]
            for j, style in zip(range(3), ("-o", "--s", ":^")):
                ys = [r[f"{key}_{j}"] if r[f"{key}_{j}"] is not None else float("nan") for r in rs]
                ax.plot(xs, ys, style, label=f"{name}, joint {j}", markersize=4)
            bad = [xx for xx, r in zip(xs, rs) if r["status"] != "ok"]
            if bad:
                ax.plot(bad, [0] * len(bad), "rx", markersize=8)
        ax.set_xlabel(_xlabel(x))
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    ax = axs.flat[3]
    for name, rs in series.items():
        xs = [r[x] if numeric_x else k for k, r in enumerate(rs)]
        ax.plot(xs, [r["path_error_mm"] if r["path_error_mm"] is not None else float("nan") for r in rs],
                "-o", label=name)
        bad = [xx for xx, r in zip(xs, rs) if r["status"] != "ok"]
        if bad:
            ax.plot(bad, [0] * len(bad), "rx", markersize=8, label=f"{name}: failed")
    ax.set_xlabel(_xlabel(x))
    ax.set_ylabel("demo path: worst goal error [mm]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    axs.flat[0].legend(fontsize=6)
    fig.suptitle(f"armctl sweep over {', '.join(n for n, _ in grid)} (x marks: failed trials)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def record(path: Path, grid, rows: list[dict]) -> None:
    """A Rerun recording: one timeline for the swept parameter (integer, in
    the unit of TIMELINE_UNITS, or the grid index), each metric a scalar
    series per joint under sweep/<series>/<metric>/joint_<j>, failed trials
    as text log entries with their reason."""
    import rerun as rr

    x, others = _axes(grid)
    timeline, scale = TIMELINE_UNITS.get(x, (x, 1.0))
    rec = rr.RecordingStream("armhil_sweep")
    rec.save(str(path))
    for name, rs in _series(rows, others).items():
        base = "sweep/" + (name.replace(", ", "/").replace("=", "_") if others else "all")
        for k, r in enumerate(rs):
            t = int(round(r[x] * scale)) if x in NUMERIC else k
            rec.set_time(timeline, sequence=t)
            if r["status"] != "ok":
                rec.log(f"{base}/failed", rr.TextLog(f"{x}={r[x]}: {r['reason']}", level="ERROR"))
            for key in METRICS:
                for j in range(3):
                    v = r[f"{key}_{j}"]
                    if v is not None:
                        rec.log(f"{base}/{key}/joint_{j}", rr.Scalars(float(v)))
            if r["path_error_mm"] is not None:
                rec.log(f"{base}/path_error_mm", rr.Scalars(float(r["path_error_mm"])))
    rec.flush()
    rec.disconnect()
