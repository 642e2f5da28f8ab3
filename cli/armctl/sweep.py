"""armctl sweep: lockstep trials of the real firmware and plant over a grid
of parameters (payload, gain sets, link lengths, encoder noise, loss rate,
...), on a local process pool (one private bus per worker, as many workers as
cores) or as Ray tasks (--ray ADDRESS, or --ray local). Each trial steps
every joint and runs the demo path; one CSV row per trial, the same rows
whichever runner ran them. Failed trials (a fault, a timeout) are rows with
status failed and their reason. Sets up its own isolated buses: no
namespace prefix needed.

This module only parses: the work is in the armtune package (imported when
the command runs), the one layer allowed to use both the host and the plant."""

from __future__ import annotations

from .common import finite_float

PARAMETERS = """parameters (--set NAME=V1,V2,...; the grid is their product):
  payload KG            plant's end-effector mass      model_payload KG  the firmware's idea of it
  gains PRESET          configs/gains/NAME.toml       p0..p2 i0..i2 d0..d2 i_clamp0..i_clamp2  one gain
  l0 l1 l2 M            link lengths (plant and firmware)
  encoder_noise RAD     Gaussian encoder noise (std)   loss P   torque frames lost (lockstep resends)
  gravity_comp 0|1      feedforward 0|1                seed N   of the noise and the losses"""


def add_subparser(subparsers):
    p = subparsers.add_parser(
        "sweep", help="run lockstep trials over a parameter grid (local pool or Ray)", description=__doc__,
        epilog=PARAMETERS + "\n\nexamples:\n"
               "  armctl sweep --set payload=0,10,20,30 --set gains=seed-30kg,tuned-30kg --out build/payload.csv\n"
               "  armctl sweep --set encoder_noise=0,1e-4,1e-3 --gains tuned-unloaded --out build/noise.csv --ray local\n\n"
               "CSV columns: the swept names, status (ok|failed), reason, rise_s_J, overshoot_pct_J,\n"
               "  settling_s_J, sse_mrad_J for J = 0..2, path_error_mm (worst goal error on the demo path);\n"
               "  empty: the metric never happened. Beside it: FILE.json (rows and full results), FILE.png,\n"
               "  FILE.rrd (metric against the swept parameter).\n"
               "exit codes: 0 every trial ok, 1 some failed, 2 bad input")
    p.add_argument("--set", action="append", metavar="NAME=V1,V2,...", help="a swept parameter (repeatable)")
    p.add_argument("--gains", default=None, metavar="PRESET", help="gains unless swept (default: default)")
    p.add_argument("--out", required=True, metavar="FILE.csv", help="the CSV to write")
    p.add_argument("--json", default=None, metavar="FILE.json", help="default: beside --out")
    p.add_argument("--png", default=None, metavar="FILE.png", help="default: beside --out")
    p.add_argument("--rrd", default=None, metavar="FILE.rrd", help="default: beside --out")
    p.add_argument("--no-plot", action="store_true", help="no PNG")
    p.add_argument("--no-rrd", action="store_true", help="no Rerun recording")
    p.add_argument("--no-path", action="store_true", help="steps only, no demo path (path_error_mm empty)")
    p.add_argument("--goals", default=None, metavar="FILE.csv", help="the path's goals (configs/demo_path.csv)")
    p.add_argument("--amplitude", type=finite_float, default=0.2, metavar="RAD", help="step size (0.2)")
    p.add_argument("--window", type=finite_float, default=3.0, metavar="S", help="seconds measured per step (3)")
    p.add_argument("--workers", type=int, default=None, metavar="N", help="local pool size (default: cores)")
    p.add_argument("--ray", default=None, metavar="ADDRESS|local", help="run the trials as Ray tasks")
    p.set_defaults(func=_do_sweep)


def _do_sweep(args) -> int:
    from armtune.cli import do_sweep

    return do_sweep(args)
