"""A trial as data: what to run (gains, moves, plant and model, noise, loss),
as a JSON-able dict, so that the same trial runs in this process, in a pool
worker, in a subprocess or as a Ray task and gives the same answer.

    spec = make_spec("seed-30kg", [step_move(1), path_move(demo_goals())], payload_kg=30)

Moves (each measured separately, from the same state: see armtune.driver):
  step  a set-point step of one joint (JOINT_TARGET mode STEP), after a hold;
  move  the same as a smooth quintic move (JOINT_TARGET mode MOVE): what
        feed-forward acts on;
  path  Cartesian goals (CART_GOAL) one after the other.
"""

from __future__ import annotations

from pathlib import Path

from armproto import ArmhilError, config
from armproto.dbc import NODE_MASK

from armhil.client import param_value_q16

GAIN_NAMES = ("p", "i", "d", "i_clamp")
#: Defaults of a step move (the moves of bench/step_table.py: +0.2 rad from home).
STEP_RAD = 0.2
HOLD_S = 0.5
WINDOW_S = 3.0


class TrialError(ArmhilError):
    """A trial spec that cannot run (bad input: one clear line)."""


def step_move(joint: int, amplitude: float = STEP_RAD, *, gravity_comp: bool = True,
              feedforward: bool = False, hold_s: float = HOLD_S,
              window_s: float = WINDOW_S) -> dict:
    return {"kind": "step", "joint": int(joint), "amplitude": float(amplitude),
            "gravity_comp": bool(gravity_comp), "feedforward": bool(feedforward),
            "hold_s": float(hold_s), "window_s": float(window_s)}


def joint_move(joint: int, amplitude: float = STEP_RAD, *, gravity_comp: bool = True,
               feedforward: bool = False, hold_s: float = HOLD_S,
               window_s: float = WINDOW_S) -> dict:
    """A smooth quintic move of one joint (the firmware's own trajectory)."""
    return dict(step_move(joint, amplitude, gravity_comp=gravity_comp, feedforward=feedforward,
                          hold_s=hold_s, window_s=window_s), kind="move")


def path_move(goals, *, gravity_comp: bool = True, feedforward: bool = False,
              hold_s: float = HOLD_S, dwell_s: float = 0.5) -> dict:
    return {"kind": "path", "goals": [[float(v) for v in g] for g in goals],
            "gravity_comp": bool(gravity_comp), "feedforward": bool(feedforward),
            "hold_s": float(hold_s), "dwell_s": float(dwell_s)}


def demo_goals(path: str | Path | None = None) -> list[list[float]]:
    """The demo path's goals (configs/demo_path.csv by default)."""
    from armhil.geometry import read_goals

    return [list(g) for g in read_goals(path or config.CONFIG_DIR / "demo_path.csv")]


def gains_of(preset: str | dict) -> dict:
    """{p, i, d, i_clamp: [3 floats]} and the preset's options, from a preset
    name/path (configs/gains) or a dict of the same shape."""
    g = config.gains(preset) if isinstance(preset, str) else preset
    out = {k: [float(x) for x in g[k]] for k in GAIN_NAMES}
    for k in ("d_filter_hz", "d_on_measurement"):
        if k in g:
            out[k] = g[k]
    return out


def make_spec(gains: str | dict, moves: list[dict], *, payload_kg: float | None = None,
              model_payload_kg: float | None = None, links_m=None, encoder_noise_rad: float = 0.0, loss: float = 0.0,
              seed: int = 0, node: int = 1, record: bool = False,
              wall_timeout_s: float = 600.0, label: str | None = None) -> dict:
    """A trial as a JSON-able dict (see the module's doc for the moves)."""
    return {"gains": gains_of(gains), "moves": list(moves),
            "payload_kg": None if payload_kg is None else float(payload_kg),
            "model_payload_kg": None if model_payload_kg is None else float(model_payload_kg),
            "links_m": None if links_m is None else [float(v) for v in links_m],
            "encoder_noise_rad": float(encoder_noise_rad), "loss": float(loss), "seed": int(seed),
            "node": int(node), "record": bool(record), "wall_timeout_s": float(wall_timeout_s),
            "label": label}


def check_spec(spec: dict) -> None:
    """TrialError (one line) for a spec that cannot run."""
    g = spec["gains"]
    for k in GAIN_NAMES:
        v = g.get(k)
        if not (isinstance(v, list) and len(v) == 3):
            raise TrialError(f"gains.{k} must be three numbers, got {v!r}")
        for j, x in enumerate(v):
            param_value_q16(k, float(x))     # the firmware's own range, or ArmhilError
    if not spec["moves"]:
        raise TrialError("a trial needs at least one move")
    for mv in spec["moves"]:
        kind = mv.get("kind")
        if kind in ("step", "move"):
            if mv["joint"] not in (0, 1, 2) or not 0 < abs(mv["amplitude"]) <= 2.0:
                raise TrialError(f"a {kind} needs joint 0..2 and 0 < |amplitude| <= 2 rad: {mv}")
            if not (mv["window_s"] >= 0.05 and mv["hold_s"] >= 0.0):
                raise TrialError(f"a {kind} needs window_s >= 0.05 s and hold_s >= 0: {mv}")
        elif kind == "path":
            if not mv["goals"]:
                raise TrialError("a path needs goals")
        else:
            raise TrialError(f"unknown move kind {kind!r} (step, move or path)")
    if not 0.0 <= spec["loss"] < 1.0:
        raise TrialError(f"loss must be a probability 0 <= p < 1, got {spec['loss']}")
    if not 0.0 <= spec["encoder_noise_rad"] <= 0.05:
        raise TrialError(f"encoder noise must be 0..0.05 rad, got {spec['encoder_noise_rad']}")
    if spec["payload_kg"] is not None and not 0.0 <= spec["payload_kg"] <= 200.0:
        raise TrialError(f"payload must be 0..200 kg, got {spec['payload_kg']}")
    if not 0 <= spec["node"] <= NODE_MASK:
        raise TrialError(f"node must be 0..{NODE_MASK}")


def describe_move(mv: dict) -> str:
    gc = "gc on" if mv["gravity_comp"] else "gc off"
    ff = ", ff" if mv.get("feedforward") else ""
    if mv["kind"] == "path":
        return f"path of {len(mv['goals'])} goals, {gc}{ff}"
    return f"{mv['kind']} joint {mv['joint']} {mv['amplitude']:+g} rad, {gc}{ff}"
