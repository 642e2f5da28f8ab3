"""One trial: a spec (armtune.spec) run on a fresh test rig (armrig.Rig: the
real firmware and the real PyBullet plant in lockstep on a private bus),
its moves driven and measured by armtune.driver; a JSON-able result.

    result = run_trial(make_spec("seed-30kg", [step_move(1)], payload_kg=30))

Deterministic: the rig schedules every frame at a tick, so the same spec
gives the same ticks, the same torques, bit for bit, whatever the machine's
load; `outcome(result)` is what must be equal (the "run" part is how this run
went on this machine). A trial runs only inside a private network namespace:
the process's own (armproto.netns.enter: the pool workers of armtune.runner,
`python -m armtune.trial`), or, with allow_shared_namespace, the one the
caller runs in (scripts/armhil-ns: the tests).

Result: {"label", "status": "ok" | "failed", "reason", "failure_kind":
"trial" (the gains or firmware failed it) | "infrastructure" (the machine
did: a crash, a timeout; a search must not score it) | "spec", "gains" (in
force, per joint), "moves" (one dict each, see armtune.driver),
"frames_foreign" (frames of another arm: 0 unless isolation broke), "run"}.
"""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
import time

from armproto import ArmhilError, config, netns

from armrig import Rig, RigError

from .driver import run_moves
# the spec's names, so that one import gives a caller everything of a trial
from .spec import (GAIN_NAMES, HOLD_S, STEP_RAD, WINDOW_S, TrialError, check_spec,  # noqa: F401
                   demo_goals, describe_move, gains_of, joint_move, make_spec, path_move, step_move)


class TrialTimeout(Exception):
    """The trial's wall-clock budget ran out (the machine's failure, not the gains')."""


def run_trial(spec: dict, *, allow_shared_namespace: bool = False) -> dict:
    """Run one trial; the result dict (see the module's doc)."""
    if not (netns.entered() or (allow_shared_namespace and os.environ.get("ARMHIL_NETNS") == "1")):
        raise TrialError("a trial runs only inside a private network namespace "
                         "(armproto.netns.enter(), or the runners of armtune.runner)")
    spec = copy.deepcopy(spec)
    robot = config.robot()
    if spec.get("links_m"):
        robot["geometry"]["links_m"] = list(spec["links_m"])
    check_spec(spec)
    t_wall = time.monotonic()
    # the firmware in this process where it is built (armrig.inproc): the same
    # frames byte for byte as on the private bus, without a socket per frame
    from armrig import inproc
    rig = Rig(gains="default", payload_kg=spec["payload_kg"],
              bus="inproc" if inproc.unavailable() is None else "private",
              model_payload_kg=spec.get("model_payload_kg"), robot=robot,
              encoder_noise_rad=spec["encoder_noise_rad"], frame_loss=spec["loss"],
              seed=spec["seed"], node=spec["node"],
              answer_timeout_s=min(60.0, spec["wall_timeout_s"]))
    abort = None
    moves, gains, failure, records = [], {}, None, []
    try:
        rig.start()
        deadline = t_wall + spec["wall_timeout_s"]

        def watchdog(r):
            if time.monotonic() > deadline:
                raise TrialTimeout(f"timeout: not done after {spec['wall_timeout_s']:g} s of wall time "
                               f"(at tick {r.tick})")
        rig.hooks.append(watchdog)
        moves, gains, failure, records = run_moves(rig, spec)
    except (RigError, TrialTimeout) as e:
        abort = str(e)
    finally:
        logs = str(rig.log_dir) if abort else None
        rig.close()
    if abort:
        failure = abort
        for mv in spec["moves"][len(moves):]:
            moves.append({**{k: mv[k] for k in mv if k != "goals"}, "status": "failed",
                          "reason": "not run: " + abort})
    counters = {}
    for page in rig.counters.values():
        for k, v in page.items():
            if k.startswith("FC_") and k != "FC_PAGE":
                counters[k[3:].lower()] = int(v)
    result = {
        "label": spec.get("label"),
        "status": "failed" if failure else "ok",
        "reason": failure,
        "failure_kind": None if not failure else "infrastructure" if abort else "trial",
        "gains": {k: [gains.get(k, {}).get(j) for j in range(3)] for k in GAIN_NAMES},
        "moves": moves,
        "frames_foreign": rig.frames_foreign,
        # how this run went on this machine: not part of the result proper
        # (resends and their echoes depend on the load, the physics does not)
        "run": {"wall_s": round(time.monotonic() - t_wall, 3), "ticks": rig.tick,
                "resends": rig.resends, "stale_torque": rig.run_data.duplicates,
                "frames_ours": rig.frames_ours, "firmware_counters": counters},
    }
    if spec.get("record"):
        result["records"] = records
    if logs:
        result["run"]["logs"] = logs
    return result


def outcome(result: dict) -> dict:
    """A result without how the run went on this machine ("run"): what must
    be the same for the same spec, whichever runner ran it."""
    return {k: v for k, v in result.items() if k != "run"}


def run_isolated(spec: dict) -> dict:
    """run_trial in a fresh process in a fresh private namespace (`python -m
    armtune.trial`): what a Ray task calls, since a Ray worker has threads and
    cannot move into a namespace itself."""
    r = subprocess.run([sys.executable, "-m", "armtune.trial"], input=json.dumps(spec),
                       capture_output=True, text=True)
    if r.returncode != 0 or not r.stdout.strip():
        return failed_result(spec, f"trial process exited with code {r.returncode}: "
                             + (r.stderr.strip().splitlines() or ["(no output)"])[-1])
    return json.loads(r.stdout)


def failed_result(spec: dict, reason: str, kind: str = "infrastructure") -> dict:
    """The result of a trial that could not run at all: every move failed.
    kind: "infrastructure" (a crash, a timeout) or "spec" (bad input)."""
    return {"label": spec.get("label"), "status": "failed", "reason": reason,
            "failure_kind": kind,
            "gains": {k: [None] * 3 for k in GAIN_NAMES},
            "moves": [{**{k: mv[k] for k in mv if k != "goals"}, "status": "failed",
                       "reason": "not run: " + reason} for mv in spec.get("moves", [])],
            "frames_foreign": None,
            "run": {"wall_s": None, "ticks": None, "resends": None, "stale_torque": None,
                    "frames_ours": None, "firmware_counters": {}}}


def main(argv=None) -> int:
    """`python -m armtune.trial`: one trial spec (JSON) on stdin, its result
    (JSON) on stdout, run in a private network namespace of its own."""
    import argparse

    argparse.ArgumentParser(prog="python -m armtune.trial", description=main.__doc__ + (
        " A Ray task of `armctl sweep --ray` runs it; a spec is armtune.spec.make_spec()'s dict."
    )).parse_args(argv)
    try:
        spec = json.loads(sys.stdin.read())
    except ValueError as e:
        print(f"python -m armtune.trial: stdin is not a trial spec (JSON): {e}", file=sys.stderr)
        return 2
    try:
        netns.enter()
        result = run_trial(spec)
    except TrialError as e:
        result = failed_result(spec, str(e), "spec")
    except ArmhilError as e:
        result = failed_result(spec, str(e))
    except Exception as e:   # a crash is a failed trial with its reason, never a lost one
        result = failed_result(spec, f"internal error: {type(e).__name__}: {e}")
    sys.stdout.write(json.dumps(result) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
