"""armctl kin (host/armhil/cli/kin.py): through the real armctl parser
(armctl.main) when it registers `kin`, else through a minimal parser."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from helpers import reference as ref
from armctl import kin as kin_cli
from armctl.common import Parser

pytestmark = [pytest.mark.unit, pytest.mark.usefixtures("fwcore_lib")]


def run(capsys, *argv):
    try:
        from armctl import main as main_mod

        main = main_mod.main
        if "kin" not in getattr(main_mod, "SUBCOMMANDS", ()):
            raise ImportError
    except ImportError:
        main = kin_cli.main
    try:
        rc = main(list(argv))
    except SystemExit as e:
        rc = e.code
    out, err = capsys.readouterr()
    return rc, out, err


def test_fk_json_negative_positionals(capsys):
    rc, out, _ = run(capsys, "kin", "fk", "0", "-1.2", "0.5", "--json")
    assert rc == 0
    p = json.loads(out)["p"]
    assert np.allclose(p, ref.fk_closed([0, -1.2, 0.5], (1, 1, 1))[0], atol=2e-5)
    rc, out, _ = run(capsys, "kin", "fk", "-1e-3", "-.5", "-2", "--json")
    assert rc == 0 and np.allclose(json.loads(out)["p"], ref.fk_closed([-1e-3, -.5, -2], (1, 1, 1))[0], atol=2e-5)


def test_fk_links_override_and_table(capsys):
    rc, out, _ = run(capsys, "kin", "fk", "0.3", "0.6", "-1.2", "--links", "0.5", "2", "1.5", "--json")
    assert rc == 0
    assert np.allclose(json.loads(out)["p"], ref.fk_closed([0.3, 0.6, -1.2], (0.5, 2, 1.5))[0], atol=2e-5)
    rc, out, _ = run(capsys, "kin", "fk", "0.3", "0.6", "-1.2")
    assert rc == 0 and out.splitlines()[0].startswith("x") and "m" in out


def test_ik_json(capsys):
    p = [1.2, -0.3, 1.4]
    rc, out, _ = run(capsys, "kin", "ik", *map(str, p), "--json")
    d = json.loads(out)
    assert rc == 0 and d["reachable"] is True and len(d["solutions"]) == 4
    seed = ref.ik(np.array([p]), (1, 1, 1))[0][:2]  # Task F's q_a, q_b
    for qs in seed:
        assert any(np.max(np.abs(ref.wrap(np.array(q) - qs))) < 5e-5 for q in d["solutions"])
    for q in d["solutions"]:
        assert np.allclose(ref.fk_closed(q, (1, 1, 1))[0], p, atol=5e-5)
    rc, out, _ = run(capsys, "kin", "ik", *map(str, p))
    assert rc == 0 and "elbow A" in out


def test_ik_unreachable_exit_1(capsys):
    rc, out, err = run(capsys, "kin", "ik", "3", "0", "1", "--json")
    assert rc == 1
    assert json.loads(out) == {"reachable": False, "solutions": []}
    assert err.strip().endswith("outside_outer_shell") and len(err.strip().splitlines()) == 1


def test_ws(capsys):
    rc, out, _ = run(capsys, "kin", "ws", "0.5", "-0.2", "1.0", "--json")
    assert rc == 0 and json.loads(out) == {"reachable": True, "reason": None}
    rc, out, _ = run(capsys, "kin", "ws", "0", "0", "-1.5", "--json")
    assert rc == 1 and json.loads(out) == {"reachable": False, "reason": "outside_outer_shell"}
    rc, out, _ = run(capsys, "kin", "ws", "0.2", "0", "1", "--links", "1", "1", "0.5", "--json")
    assert rc == 1 and json.loads(out)["reason"] == "inside_inner_shell"
    rc, out, _ = run(capsys, "kin", "ws", "1e6", "0", "0", "--json")
    assert rc == 1 and json.loads(out)["reason"] == "outside_outer_shell"


def test_ws_on_the_outer_shell_and_below_the_floor(capsys):
    """`armctl kin ws 1.2 0 2.6`: on the shell, reachable (it was refused as
    outside_outer_shell by Q24 rounding); below the floor is refused."""
    rc, out, _ = run(capsys, "kin", "ws", "1.2", "0", "2.6", "--json")
    assert rc == 0 and json.loads(out) == {"reachable": True, "reason": None}
    rc, out, _ = run(capsys, "kin", "ws", "1.5", "0", "-0.1", "--json")
    assert rc == 1 and json.loads(out)["reason"] == "below_floor"


def test_jac(capsys):
    q, qd = [0.3, -0.4, 1.1], [1.0, -2.0, 0.5]
    rc, out, _ = run(capsys, "kin", "jac", *map(str, q), "--qdot", *map(str, qd), "--json")
    assert rc == 0
    d = json.loads(out)
    Jr = ref.jacobian(q, (1, 1, 1))[0]
    assert np.allclose(d["J"], Jr, atol=1e-4 * np.abs(Jr).max())
    assert np.allclose(d["xdot"], Jr @ qd, atol=1e-4)
    rc, out, _ = run(capsys, "kin", "jac", *map(str, q))
    assert rc == 0 and "det J" in out


@pytest.mark.parametrize("argv", [
    ("kin", "fk", "0", "abc", "1"),
    ("kin", "fk", "0", "nan", "1"),
    ("kin", "ik", "inf", "0", "1"),
    ("kin", "ws", "0", "-inf", "1"),
    ("kin", "jac", "0", "0", "0", "--qdot", "1", "x", "2"),
    ("kin", "fk", "0", "1"),
    ("kin", "fk", "0", "0", "0", "--links", "1", "-1", "1"),
    ("kin", "fk", "9", "0", "0"),
])
def test_bad_input_exit_2(capsys, argv):
    rc, out, err = run(capsys, *argv)
    assert rc == 2
    assert out == "" and len(err.strip().splitlines()) == 1 and "error" in err


def test_add_subparser_contract():
    p = Parser(prog="armctl")
    kin_cli.add_subparser(p.add_subparsers(dest="command"))
    args = p.parse_args(["kin", "fk", "0", "-1.2", "0.5"])
    assert args.func is kin_cli._do_kin and (args.Q0, args.Q1, args.Q2) == (0.0, -1.2, 0.5)
    assert not math.isnan(args.Q1)
