"""armctl tune: find PID gains automatically, on lockstep trials of the real
firmware and plant, each on a private bus of its own (no namespace prefix
needed: tune sets up its isolated buses itself).

Gains are set over CAN (PARAM_SET, read back), each joint is stepped through
the firmware, and the steps are scored by armctl step's metrics (rise 10-90 %,
overshoot, settling 2 %, steady-state error) against --spec, with penalties
for saturation, faults and torque chatter; optuna searches, starting from a
step-response identification of each joint's inertia. Deterministic: the
same --seed (and --batch) give the same gains. Writes a gains preset, a ROS
controller_settings.yaml and a report with the tuned gains next to the
seed's table for that payload (Table 3 or 8), measured on the same moves.

Never worse than the seed: a joint gets new gains only if they are no worse
than the seed's table on rise, settling and steady-state error (within what
the sensor resolves) and on overshoot (or within the spec's overshoot bound,
5 % without one), with gravity compensation as --gc asks, and better on one
of them; otherwise it keeps the seed's gains, and the output names the
metric that blocked it (seed's value, best candidate's). The preset and the
seed's table are then run again side by side on the same moves (one run
each: the same trial gives the same result); a joint worse there (its own
step, or another joint's while it holds) tries its search's next two
candidates, then goes back to the seed's gains too. A gain the search pushed
to the top of its range (the firmware's parameter table, or the effort
limit) is reported.

This module only parses: the work is in the armtune package (imported when
the command runs), the one layer allowed to use both the host and the plant."""

from __future__ import annotations

from .common import finite_float

#: The seed's own step per joint and gc setting as the bounds: the search
#: then aims at what the acceptance checks. Absolute bounds can lead it to
#: trade a metric the seed is better at for one the spec asks for (at 30 kg
#: they pushed p and i to the top of their range, worse on sse and overshoot).
DEFAULT_SPEC = "seed"
DEFAULT_TRIALS = 40

EXIT_CODES = """exit codes (--out is written in 0, 1 and 3, and is never worse than the seed):
  0  new gains on every tuned joint, no worse than the seed on any metric and better on one,
     within the spec's bounds (the word seed asks for that much; its stricter aim, settling
     shorter everywhere, is printed as "spec met" or what it missed)
  1  as 0, but outside a bound of the spec (e.g. settling<=0.5s) on some joint
  2  bad input or set-up (nothing written)
  3  the seed's gains kept on some joint: no candidate was at least as good there (the
     blocking metric is printed); the other joints as in 0 or 1"""


def add_subparser(subparsers):
    p = subparsers.add_parser(
        "tune", help="tune PID gains automatically (optuna on lockstep trials)", description=__doc__,
        epilog="examples:\n"
               "  armctl tune --joint all --payload 30 --seed 1 \\\n"
               "      --out configs/gains/my-30kg.toml --report build/tune-30kg.json\n"
               "  armctl tune --joint 2 --start p=50,i=0,d=0 --trials 12 --spec 'overshoot<=20%,settling<=1.5s'\n\n"
               "REPORT.json: {\"joints\": [{\"joint\": 0, \"tuned\": {\"p\", \"i\", \"d\", \"i_clamp\", \"rise_s\",\n"
               "  \"overshoot_pct\", \"settling_s\", \"sse_mrad\"}, \"seed\": {same keys}, \"kept_seed\",\n"
               "  \"blocked_by\": [{\"joint\", \"gravity_comp\", \"metric\", \"seed\", \"candidate\"}], \"at_limit\"},\n"
               "  ...], \"side_by_side\": ..., \"trials\": ...}; a metric that never happened in the window is\n"
               "  null. Metrics are those of the gc setting tuned first.\n" + EXIT_CODES)
    p.add_argument("--joint", default="all", help="0, 1, 2 or all (default all)")
    p.add_argument("--payload", type=finite_float, default=None, metavar="KG",
                   help="end-effector mass, kg (default configs/robot.toml ee_mass_kg)")
    p.add_argument("--spec", default=DEFAULT_SPEC,
                   help="bounds on the step metrics, e.g. 'overshoot<=5%%,settling<=0.5s,sse<=0.5mrad,"
                        "rise<=0.3s', or the word seed: the seed's own step of each joint as the bounds "
                        "(no worse anywhere, settling shorter). Default seed: the search then aims at "
                        "what the acceptance checks; absolute bounds can lead it to trade a metric the "
                        "seed is better at for one the spec asks for, and such gains are then not written")
    p.add_argument("--trials", type=int, default=DEFAULT_TRIALS, metavar="N",
                   help=f"trials per joint (default {DEFAULT_TRIALS}: about 4 minutes for three joints, "
                        "--gc both, on 2 cores)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="the search's seed (default 0)")
    p.add_argument("--start", default=None, metavar="p=P,i=I,d=D",
                   help="gains to start from (measured and reported; the search starts at the "
                        "identification's pole placement)")
    p.add_argument("--base", default=None, metavar="PRESET",
                   help="gains of the joints not (yet) tuned (default the seed's table for the payload)")
    p.add_argument("--gc", choices=("on", "off", "both"), default="both",
                   help="score steps with gravity compensation on, off or both (default both)")
    p.add_argument("--amplitude", type=finite_float, default=0.2, metavar="RAD", help="step size (0.2)")
    p.add_argument("--window", type=finite_float, default=3.0, metavar="S",
                   help="simulated seconds measured after each step (3)")
    p.add_argument("--batch", type=int, default=4, metavar="N",
                   help="trials asked of optuna at once, run in parallel (4; part of the determinism)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local pool size (default: as many as cores)")
    p.add_argument("--ray", default=None, metavar="ADDRESS|local", help="run the trials as Ray tasks")
    p.add_argument("--out", default=None, metavar="PRESET.toml", help="write the tuned preset here")
    p.add_argument("--ros", default=None, metavar="FILE.yaml",
                   help="write a ROS controller_settings.yaml here (default: beside --out)")
    p.add_argument("--report", default=None, metavar="REPORT.json", help="write the report here")
    p.set_defaults(func=_do_tune)


def _do_tune(args) -> int:
    from armtune.cli import do_tune

    return do_tune(args)
