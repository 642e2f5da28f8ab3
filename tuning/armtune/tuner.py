"""armctl tune: PID gains per joint found by optuna on lockstep trials of the
real firmware and plant, scored by armtune.score, compared with the seed.

Procedure, per tuned joint (in order 0, 1, 2; the other joints hold with the
gains found so far, at first the base preset's):
  1. identification: the base gains' step of that joint (gravity compensation
     on) is recorded and the joint's effective inertia J fitted
     (armtune.identify); a pole placement (zeta = 1, a small integral, omega
     from the settling bound, the effort limit and the base gains' own
     bandwidth) is the search's first point, the base gains themselves the
     second;
  2. search: optuna's TPE sampler over omega (a factor 4 either way of the
     first point), zeta (0.4..20: the seed's tables are overdamped), the integral share kappa (1e-6..1, below 1e-4 no integral) and the
     integral clamp (0.5 N*m..the effort limit), all log-uniform; p, i, d
     follow from identify.gains, rounded to 3 significant digits and clipped
     to the firmware's own range. Each trial steps the joint with gravity
     compensation on, off, or both (--gc), as one lockstep trial; trials run
     in batches (--batch) on the pool or Ray and are told to the study in the
     order they were asked, so that a seed and a batch size give the same
     gains whatever the number of workers or the machine's load.
  3. best: the lowest cost; among trials that meet the spec, if any.
A trial the gains failed (a fault) is scored with a penalty; one the machine
failed (a timeout, a crash) is told to optuna as FAIL: both are listed in the
report with their reason.

Then the tuned gains and the seed's table at that payload (Table 3 below
15 kg, Table 8 above) are measured side by side on the same moves: each
joint's step and the demo path, gravity compensation on and off.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Callable

from armproto import ArmhilError, config
from armhil.client import param_range

from . import identify
from .runner import run_trials
from .score import CHATTER_NM, FAILED_COST, SEED, meets, parse_spec, spec_text, trial_cost
from .trial import GAIN_NAMES, demo_goals, gains_of, make_spec, path_move, step_move

SEED_PRESETS = (("seed-unloaded", 0.01), ("seed-30kg", 30.0))


def seed_preset_for(payload_kg: float) -> str:
    """The seed's own table for this payload: Table 3 (0.01 kg) or Table 8 (30 kg)."""
    return min(SEED_PRESETS, key=lambda p: abs(p[1] - payload_kg))[0]


def sig3(v: float) -> float:
    return float(f"{v:.3g}") if v > 0 else 0.0


def parse_start(text: str) -> dict[str, float]:
    """"p=50,i=0,d=0[,i_clamp=0]" -> gains of one joint."""
    out = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        k, _, v = part.partition("=")
        if k not in GAIN_NAMES:
            raise ArmhilError(f"--start {part!r}: gain must be one of {', '.join(GAIN_NAMES)}")
        try:
            out[k] = float(v)
        except ValueError:
            raise ArmhilError(f"--start {part!r}: not a number") from None
        lo, hi = param_range(k)
        if not lo <= out[k] <= hi:
            raise ArmhilError(f"--start {part!r}: {k} must be {lo:g}..{hi:g}")
    return out


@dataclass
class TuneOptions:
    joints: list[int]
    payload_kg: float
    spec: dict[str, float]
    trials: int = 40
    seed: int = 0
    base: str | None = None            # preset the untuned joints hold with (default: the seed's)
    start: dict[str, float] | None = None
    gc: str = "both"                   # on | off | both
    amplitude: float = 0.2
    window_s: float = 3.0
    batch: int = 4
    workers: int | None = None
    ray: str | None = None
    on_trial: Callable[[str, dict], None] | None = field(default=None, repr=False)


def _gc_modes(gc: str) -> list[bool]:
    return {"on": [True], "off": [False], "both": [True, False]}[gc]


def _with_joint(gains: dict, j: int, g: dict) -> dict:
    out = {k: list(v) if isinstance(v, list) else v for k, v in gains.items()}
    for k in GAIN_NAMES:
        if k in g:
            out[k][j] = float(g[k])
    return out


def _limits(effort: float) -> dict[str, tuple[float, float]]:
    lim = {k: param_range(k) for k in GAIN_NAMES}
    lim["i_clamp"] = (lim["i_clamp"][0], min(lim["i_clamp"][1], effort))
    return lim


#: An integral share below this is no integral at all (i = 0, i_clamp = 0, as
#: the seed's tables have on joints 0 and 2): a third of kappa's range.
KAPPA_OFF = 1e-4


def candidate(J: float, params: dict, lim: dict) -> dict:
    p, i, d = identify.gains(J, params["omega"], params["zeta"], params["kappa"])
    g = {"p": p, "i": i, "d": d, "i_clamp": params["i_clamp"]}
    if params["kappa"] < KAPPA_OFF:
        g["i"] = g["i_clamp"] = 0.0
    return {k: min(lim[k][1], max(lim[k][0], sig3(v))) for k, v in g.items()}


def _metrics(m: dict) -> dict:
    return {k: m.get(k) for k in ("rise_s", "overshoot_pct", "settling_s", "sse_mrad")}


def tune(opt: TuneOptions) -> dict:
    """Run the whole procedure; the report (dict, see armctl tune --help)."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    robot = config.robot()
    effort = robot["limits"]["effort_nm"]
    seed_name = seed_preset_for(opt.payload_kg)
    seed_g = gains_of(seed_name)
    current = gains_of(opt.base or seed_name)
    report: dict = {"payload_kg": opt.payload_kg, "spec": spec_text(opt.spec), "seed": opt.seed,
                    "trials_per_joint": opt.trials, "batch": opt.batch, "gravity_comp": opt.gc,
                    "seed_preset": seed_name, "base_preset": opt.base or seed_name, "joints": [],
                    "trials": []}
    modes = _gc_modes(opt.gc)

    def moves_for(j: int) -> list[dict]:
        return [step_move(j, opt.amplitude, gravity_comp=gc, window_s=opt.window_s) for gc in modes]

    def run(specs: list[dict], what: str) -> list[dict]:
        def progress(k, r):
            if opt.on_trial:
                opt.on_trial(what, r)
        return run_trials(specs, workers=opt.workers, ray=opt.ray, progress=progress)

    # 1. identification (all tuned joints at once) and the start point, if any
    ident_specs = [make_spec(current, [step_move(j, opt.amplitude, gravity_comp=True,
                                                 window_s=min(opt.window_s, 1.0))],
                             payload_kg=opt.payload_kg, record=True, label=f"identify joint {j}")
                   for j in opt.joints]
    start_specs = []
    if opt.start:
        for j in opt.joints:
            g = _with_joint(current, j, {k: opt.start.get(k, 0.0) for k in GAIN_NAMES})
            start_specs.append(make_spec(g, moves_for(j), payload_kg=opt.payload_kg,
                                         label=f"start joint {j}"))
    results = run(ident_specs + start_specs, "identify")
    inertia = {}
    for j, r in zip(opt.joints, results[:len(ident_specs)]):
        if not r.get("records"):
            raise ArmhilError(f"identification of joint {j} failed: {r['reason']}")
        rec = r["records"][0]
        inertia[j] = identify.inertia(rec["q"], rec["tau"], j)
    starts = dict(zip(opt.joints, results[len(ident_specs):]))

    for j in opt.joints:
        J = inertia[j]
        lim = _limits(effort[j])
        bounds = {gc: {k: v for k, v in opt.spec.items() if k != SEED} for gc in modes}
        if SEED in opt.spec:
            # the seed's own step of this joint, with the others as the candidates
            # will have them: its metrics are the bounds (within TIE), settling shorter
            r = run([make_spec(_with_joint(current, j, {k: seed_g[k][j] for k in GAIN_NAMES}),
                               moves_for(j), payload_kg=opt.payload_kg, label=f"seed joint {j}")],
                    f"joint {j}")[0]
            for m in r["moves"]:
                bounds[m["gravity_comp"]] = seed_bounds(m, bounds[m["gravity_comp"]], opt.window_s)

        def spec_of(m, bounds=bounds):
            return bounds[m["gravity_comp"]]
        w0 = identify.omega_for(J, min([b.get("settling_s", 9.9) for b in bounds.values()]),
                                opt.amplitude, effort[j])
        # the base gains as a point of the same space: the search must cover them
        base_pt = identify.placement(J, current["p"][j], current["i"][j], current["d"][j])
        w0 = max(w0, base_pt["omega"])
        first = {"omega": w0, "zeta": 1.0, "kappa": 0.02, "i_clamp": min(lim["i_clamp"][1], 50.0)}
        dists = {"omega": optuna.distributions.FloatDistribution(max(0.5, w0 / 4), min(150.0, w0 * 4), log=True),
                 "zeta": optuna.distributions.FloatDistribution(0.4, 20.0, log=True),
                 "kappa": optuna.distributions.FloatDistribution(KAPPA_OFF / 100, 1.0, log=True),
                 "i_clamp": optuna.distributions.FloatDistribution(0.5, lim["i_clamp"][1], log=True)}
        sampler = optuna.samplers.TPESampler(seed=opt.seed * 1009 + j, multivariate=True,
                                             n_startup_trials=max(3, min(10, opt.trials // 3)))
        study = optuna.create_study(direction="minimize", sampler=sampler)
        study.enqueue_trial(first)
        if base_pt["omega"] > 0:
            study.enqueue_trial({k: min(d.high, max(d.low, base_pt.get(k, current["i_clamp"][j] or d.low)))
                                 for k, d in dists.items()})
        rows = []
        done = 0
        while done < opt.trials:
            asked = [study.ask(dists) for _ in range(min(opt.batch, opt.trials - done))]
            cands = [candidate(J, t.params, lim) for t in asked]
            specs = [make_spec(_with_joint(current, j, g), moves_for(j), payload_kg=opt.payload_kg,
                               label=f"joint {j} trial {t.number}") for t, g in zip(asked, cands)]
            for t, g, r in zip(asked, cands, run(specs, f"joint {j}")):
                steps = [m for m in r["moves"] if m["kind"] == "step"]
                row = {"joint": j, "trial": t.number, **g, "status": r["status"], "reason": r["reason"],
                       "cases": [{"gravity_comp": m["gravity_comp"], **_metrics(m),
                                  "saturated_ms": m.get("saturated_ms"), "chatter_nm": m.get("chatter_nm")}
                                 for m in steps]}
                if r.get("failure_kind") == "infrastructure":
                    study.tell(t, state=optuna.trial.TrialState.FAIL)
                    row["cost"] = None
                else:
                    row["cost"] = round(trial_cost(r, spec_of), 6)
                    row["meets_spec"] = r["status"] == "ok" and all(meets(m, spec_of(m)) for m in steps)
                    study.tell(t, row["cost"])
                rows.append(row)
            done += len(asked)
        scored = [r for r in rows if r["cost"] is not None]
        if not scored:
            raise ArmhilError(f"joint {j}: every trial failed ({rows[-1]['reason']})")
        good = [r for r in scored if r.get("meets_spec")]
        best = min(good or scored, key=lambda r: (r["cost"], r["trial"]))
        current = _with_joint(current, j, best)
        entry = {"joint": j, "inertia_kgm2": round(J, 4),
                 "bounds": [{"gravity_comp": gc, **b} for gc, b in bounds.items()], "first_point": {k: round(v, 4) for k, v in first.items()},
                 "best_trial": best["trial"], "meets_spec": bool(best.get("meets_spec")),
                 "tuned": {**{k: best[k] for k in GAIN_NAMES}, **_metrics(best["cases"][0])},
                 "tuned_cases": best["cases"]}
        if j in starts:
            s = starts[j]
            entry["start"] = {**{k: opt.start.get(k, 0.0) for k in GAIN_NAMES}, "status": s["status"],
                              "reason": s["reason"], "cost": round(trial_cost(s, spec_of), 6),
                              "meets_spec": s["status"] == "ok" and all(
                                  meets(m, spec_of(m)) for m in s["moves"] if m["kind"] == "step"),
                              "cases": [{"gravity_comp": m["gravity_comp"], **_metrics(m)} for m in s["moves"]]}
        report["joints"].append(entry)
        report["trials"].extend(rows)
    report["gains"] = current

    # the seed's table on the same moves (the report's "seed" entries)
    report["side_by_side"] = compare(current, seed_name, opt)
    by_joint = {c["joint"]: c for c in report["side_by_side"]["steps"] if c["gravity_comp"] == modes[0]}
    for e in report["joints"]:
        s = by_joint[e["joint"]]
        e["tuned"] = {**{k: current[k][e["joint"]] for k in GAIN_NAMES}, **_metrics(s["tuned"])}
        e["seed"] = {**{k: seed_g[k][e["joint"]] for k in GAIN_NAMES}, **_metrics(s["seed"])}
    return report


def compare(tuned: dict, seed_name: str, opt: TuneOptions) -> dict:
    """Tuned gains and the seed's table on the same moves: each joint's step
    and the demo path, with gravity compensation on and off (one trial per
    preset and setting)."""
    goals = demo_goals()
    specs, keys = [], []
    for name, g in (("tuned", tuned), ("seed", gains_of(seed_name))):
        for gc in (True, False):
            moves = [step_move(j, opt.amplitude, gravity_comp=gc, window_s=opt.window_s) for j in range(3)]
            moves.append(path_move(goals, gravity_comp=gc))
            specs.append(make_spec(g, moves, payload_kg=opt.payload_kg, label=f"{name}, gc {'on' if gc else 'off'}"))
            keys.append((name, gc))
    results = run_trials(specs, workers=opt.workers, ray=opt.ray,
                         progress=(lambda k, r: opt.on_trial("compare", r)) if opt.on_trial else None)
    got = dict(zip(keys, results))
    steps, paths = [], []
    for gc in (True, False):
        for j in range(3):
            row = {"joint": j, "gravity_comp": gc}
            for name in ("tuned", "seed"):
                m = got[(name, gc)]["moves"][j]
                row[name] = {**_metrics(m), "status": m["status"], "reason": m["reason"]}
            steps.append(row)
        row = {"gravity_comp": gc}
        for name in ("tuned", "seed"):
            m = got[(name, gc)]["moves"][3]
            row[name] = {"path_error_mm": m.get("path_error_mm"), "path_time_s": m.get("path_time_s"),
                         "status": m["status"], "reason": m["reason"]}
        paths.append(row)
    return {"seed_preset": seed_name, "steps": steps, "path": paths, "verdict": verdict(steps)}


#: Ties: differences below what the plant and the encoder resolve.
TIE = {"rise_s": 1e-3, "settling_s": 1e-3, "overshoot_pct": 0.01, "sse_mrad": 1000.0 / 65536}


def seed_bounds(m: dict, user: dict, window_s: float) -> dict:
    """Bounds that ask for at least the seed's step m on every metric (within
    TIE) and a shorter settling time, and for the user's bounds besides."""
    b = dict(user)

    def tighten(key, v):
        if v is not None:
            b[key] = min(b.get(key, v), v)

    tighten("overshoot_pct", (m.get("overshoot_pct") or 0.0) + TIE["overshoot_pct"])
    if m.get("sse_mrad") is not None:
        tighten("sse_mrad", m["sse_mrad"] + TIE["sse_mrad"])
    if m.get("rise_s") is not None:
        tighten("rise_s", m["rise_s"] + TIE["rise_s"])
    b["chatter_nm"] = max(CHATTER_NM, m.get("chatter_nm") or 0.0)   # a penalty, not a bound
    settle = m.get("settling_s")
    tighten("settling_s", max(0.01, settle - 2 * TIE["settling_s"]) if settle is not None else window_s * 0.9)
    return b


def _not_worse(key: str, tuned, seed) -> bool:
    if tuned is None:
        return seed is None      # neither happened: a tie (better_settling says the rest)
    if seed is None:
        return True         # the seed's step never got there
    return tuned <= seed + TIE[key]


def verdict(steps: list[dict]) -> dict:
    """The acceptance: per joint and setting, at least as good on every
    metric (within TIE) and a shorter settling time."""
    out = []
    for row in steps:
        t, s = row["tuned"], row["seed"]
        worse = [k for k in TIE if not _not_worse(k, t[k], s[k])]
        better_settling = t["settling_s"] is not None and (s["settling_s"] is None
                                                           or t["settling_s"] < s["settling_s"])
        out.append({"joint": row["joint"], "gravity_comp": row["gravity_comp"],
                    "worse_on": worse, "better_settling": better_settling,
                    "ok": not worse and better_settling and t["status"] == "ok"})
    return {"all_ok": all(o["ok"] for o in out), "cases": out}


def markdown(report: dict) -> str:
    """The side-by-side table (README, armctl tune's output)."""
    sbs = report.get("side_by_side")
    if not sbs:
        return ""

    def f(v, nd):
        return "n/a" if v is None else f"{v:.{nd}f}"

    lines = [f"payload {report['payload_kg']:g} kg: tuned vs `{sbs['seed_preset']}`",
             "", "| joint | gc | rise s | overshoot % | settling s | sse mrad |", "|---|---|---|---|---|---|"]
    for row in sbs["steps"]:
        t, s = row["tuned"], row["seed"]
        cells = [f"**{f(t[k], nd)}** / {f(s[k], nd)}" for k, nd in
                 (("rise_s", 3), ("overshoot_pct", 2), ("settling_s", 3), ("sse_mrad", 3))]
        lines.append(f"| {row['joint']} | {'on' if row['gravity_comp'] else 'off'} | " + " | ".join(cells) + " |")
    lines += ["", "| demo path | gc | worst error mm | time s |", "|---|---|---|---|"]
    for row in sbs["path"]:
        t, s = row["tuned"], row["seed"]
        lines.append(f"| tuned / seed | {'on' if row['gravity_comp'] else 'off'} | "
                     f"**{f(t['path_error_mm'], 3)}** / {f(s['path_error_mm'], 3)} | "
                     f"**{f(t['path_time_s'], 3)}** / {f(s['path_time_s'], 3)} |")
    return "\n".join(lines)


def preset_toml(report: dict) -> str:
    g = report["gains"]
    lines = [f"# Tuned by `armctl tune` (payload {report['payload_kg']:g} kg, spec {report['spec']},",
             f"# seed {report['seed']}, {report['trials_per_joint']} trials per joint, gravity compensation",
             f"# {report['gravity_comp']}); ros_control semantics as the seed's tables.",
             f"# Compared with {report['seed_preset']} in the tune report."]
    for k in GAIN_NAMES:
        lines.append(f"{k} = [{', '.join(repr(float(v)) for v in g[k])}]")
    return "\n".join(lines) + "\n"


def ros_yaml(report: dict) -> str:
    """controller_settings.yaml in the seed's layout (configs/ros/controller_settings.yaml)."""
    g = report["gains"]
    out = [f"# The coursework's ros_control controller file (seed Figure 15's layout),",
           f"# filled with gains tuned by `armctl tune` on the armhil plant (payload",
           f"# {report['payload_kg']:g} kg, spec {report['spec']}). armhil loads it with",
           "# `armctl gains load-ros FILE`. Scored with armhil's gravity compensation",
           f"# {report['gravity_comp']}; ros_control has none: the report's side by side",
           "# has every joint with it off as well.",
           "DESE3R:", "  joint_state_controller:", "    type: joint_state_controller/JointStateController",
           "    publish_rate: 50"]
    for j in range(3):
        pid = f"p: {g['p'][j]!r}, i: {g['i'][j]!r}, d: {g['d'][j]!r}"
        if g["i_clamp"][j] > 0:
            pid += f", i_clamp: {g['i_clamp'][j]!r}"
        out += [f"  joint_{j}_position_controller:", "    type: effort_controllers/JointPositionController",
                f"    joint: joint_{j}", f"    pid: {{{pid}}}"]
    return "\n".join(out) + "\n"


__all__ = ["TuneOptions", "tune", "compare", "verdict", "markdown", "preset_toml", "ros_yaml",
           "parse_spec", "parse_start", "seed_preset_for", "FAILED_COST"]
