"""What a step response is worth: the spec a user asks for, and the cost the
search minimises.

Spec text (armctl tune --spec): comma-separated bounds on the metrics of
armhil.metrics, e.g. "overshoot<=5%,settling<=0.5s,sse<=0.5mrad,rise<=0.3s";
units: % for overshoot; s or ms for rise and settling; rad, mrad or urad for
sse. Missing bounds are not checked.

Cost of one step (lower is better), in seconds of settling time:
  settling time (the window plus the distance still to go when it never settled)
  + 0.2 x rise time
  + 5 x (sum of each bound's relative excess: (value - bound) / bound)
  + saturation: 0.01 per ms at the effort limit beyond the first 5 ms (the D
    kick of a set-point step saturates for a tick whatever the gains)
  + chatter: (mean |torque change| per tick - bound) / bound when above; the
    bound is CHATTER_NM, or the seed's own chatter where that is larger
    (spec "seed")
A trial's cost is the sum over its steps. A failed step (fault, refusal) costs
FAILED_COST plus what was measured: worse than any step that ran, and never
dropped.
"""

from __future__ import annotations

import re

from armproto import ArmhilError

#: Torque chatter tolerated before it costs, N*m of change per tick (the wire
#: resolves 0.1 N*m; a D term on the 2^-16 rad encoder jitters ~0.015*d).
CHATTER_NM = 5.0
FAILED_COST = 100.0
SAT_FREE_MS = 5.0

_UNITS = {"overshoot": {"%": 1.0, "": 1.0},
          "settling": {"s": 1.0, "ms": 1e-3, "": 1.0},
          "rise": {"s": 1.0, "ms": 1e-3, "": 1.0},
          "sse": {"mrad": 1.0, "rad": 1e3, "urad": 1e-3, "": 1.0}}
#: spec name -> result key
KEYS = {"overshoot": "overshoot_pct", "settling": "settling_s", "rise": "rise_s", "sse": "sse_mrad"}

DEFAULT_SPEC = "overshoot<=5%,settling<=0.5s,sse<=0.5mrad"


SEED = "seed"


def parse_spec(text: str) -> dict[str, float]:
    """{result key: upper bound} from the spec text; ArmhilError on anything
    else. The word "seed" among the bounds asks for the seed's own metrics
    as bounds, per joint and setting (tuner.seed_bounds): key "seed" -> 1."""
    out: dict[str, float] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        if part == SEED:
            out[SEED] = 1.0
            continue
        m = re.fullmatch(r"(\w+)\s*<=\s*([0-9.eE+-]+)\s*([a-z%]*)", part)
        if not m or m.group(1) not in _UNITS:
            raise ArmhilError(f"spec {part!r}: expected NAME<=VALUE[UNIT] with NAME one of "
                              f"{', '.join(_UNITS)}, or the word seed (e.g. {DEFAULT_SPEC})")
        name, value, unit = m.group(1), m.group(2), m.group(3)
        if unit not in _UNITS[name]:
            raise ArmhilError(f"spec {part!r}: unit of {name} must be one of "
                              f"{', '.join(u for u in _UNITS[name] if u)}")
        try:
            v = float(value) * _UNITS[name][unit]
        except ValueError:
            raise ArmhilError(f"spec {part!r}: {value!r} is not a number") from None
        if not v >= 0:
            raise ArmhilError(f"spec {part!r}: the bound must be >= 0")
        out[KEYS[name]] = v
    if not out:
        raise ArmhilError(f"empty spec (e.g. {DEFAULT_SPEC})")
    return out


def spec_text(spec: dict[str, float]) -> str:
    unit = {"overshoot_pct": "%", "settling_s": "s", "rise_s": "s", "sse_mrad": "mrad"}
    name = {v: k for k, v in KEYS.items()}
    return ",".join(SEED if k == SEED else f"{name[k]}<={v:g}{unit[k]}" for k, v in spec.items())


def violations(m: dict, spec: dict[str, float]) -> dict[str, float]:
    """Relative excess over each bound (0 where met); a metric that never
    happened (None) violates its bound more than one at the window's end."""
    out = {}
    for key, bound in spec.items():
        if key in (SEED, "chatter_nm"):
            continue
        v = m.get(key)
        if v is None:       # as if it happened at the window's end, and worse
            window = float(m.get("window_s", 3.0))
            out[key] = 1.0 + (max(0.0, (window - bound) / bound) if bound > 0 else 1.0)
        else:
            out[key] = max(0.0, (v - bound) / bound) if bound > 0 else (1.0 if v > 0 else 0.0)
    return out


def meets(m: dict, spec: dict[str, float]) -> bool:
    return m.get("status", "ok") == "ok" and all(v == 0.0 for v in violations(m, spec).values())


def step_cost(m: dict, spec: dict[str, float]) -> float:
    window = float(m.get("window_s", 3.0))
    settle = m.get("settling_s")
    if settle is None:
        # never settled: the whole window, plus how far off it still is
        settle = window + min(1.0, (m.get("sse_mrad") or 0.0) / 1e3 / max(abs(m["amplitude"]), 1e-9))
    c = settle + 0.2 * (m.get("rise_s") if m.get("rise_s") is not None else window)
    c += 5.0 * sum(violations(m, spec).values())
    c += 0.01 * max(0.0, (m.get("saturated_ms") or 0.0) - SAT_FREE_MS)
    chatter = spec.get("chatter_nm", CHATTER_NM)
    c += max(0.0, ((m.get("chatter_nm") or 0.0) - chatter) / chatter)
    if m.get("status", "ok") != "ok":
        c += FAILED_COST
    return c


def trial_cost(result: dict, spec) -> float:
    """spec: a bounds dict, or a function of a move's result giving one."""
    steps = [m for m in result["moves"] if m["kind"] in ("step", "move")]
    if not steps:
        return FAILED_COST * 2
    cost = 0.0
    for m in steps:
        if "amplitude" not in m:
            cost += FAILED_COST * 2
        else:
            cost += step_cost(m, spec(m) if callable(spec) else spec)
    if result["status"] != "ok":
        cost += FAILED_COST
    return cost
