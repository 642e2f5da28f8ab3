"""One configuration source: configs/*.toml, mapped to the firmware by one
option table (firmware/options.toml), compiled into build/armfw and exported
by it (`armfw --describe-config --json`), which the launcher
(armhil.launch.firmware) builds its argv from. The core's default
(fw_ctrl_cfg_default, generated from configs/ at build time) is what the
launcher passes; every value goes through the core's own setters and range
checks, PARAM_SET's for the gains; the host checks against the same rows.
"""

from __future__ import annotations

import json
import stat
import subprocess
import sys

import pytest

from armhil import client, fwcore
from armhil.launch import firmware as firmware_args
from armproto import ArmhilError, config
from helpers import built

pytestmark = [pytest.mark.unit, pytest.mark.usefixtures("fwcore_lib")]


def armfw(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(built("armfw")), *args], capture_output=True, text=True, timeout=30)


def printed(*args: str) -> dict:
    r = armfw("--print-config", *args)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def launcher_args(gains: str = "default", lockstep: bool = False) -> list[str]:
    cmd = firmware_args.Firmware.at(built("armfw")).command(
        "udp_multicast:239.74.1.1:43113", node=1, lockstep=lockstep, gains=config.gains(gains))
    assert cmd[0] == str(built("armfw")) and cmd[1] == "--can"
    return cmd[3:]


def test_the_firmware_default_is_what_the_launcher_passes():
    """fw_ctrl_cfg_default() (generated from configs/) and armfw configured
    by the launcher from configs/ agree on every option, exactly."""
    assert printed() == printed(*launcher_args())


def test_the_firmware_default_is_the_toml():
    """... and both are configs/*.toml, to the core's resolution (Q16 at worst)."""
    rows = firmware_args.describe(built("armfw"))
    want = firmware_args.config_values(rows, config.gains("default"))
    got = printed()
    assert set(want) == {r["name"] for r in rows if r["source"]}
    for name, v in want.items():
        vals = [float(x) for x in (v if isinstance(v, list) else [v])]
        g = [float(x) for x in got[name]]
        assert len(g) in (len(vals), 3) and len(vals) in (1, len(g)), name
        for k, x in enumerate(g):
            assert x == pytest.approx(vals[0 if len(vals) == 1 else k], abs=2 ** -16), name
    # every watchdog on, the floor at the ground plane
    assert got["encoder-jump"][0] > 0 and got["following-error-ms"][0] > 0
    assert got["saturation-ms"][0] > 0 and got["host-timeout-ms"][0] > 0
    assert got["joint-limit-margin"][0] > 0 and got["floor"] == [0]


def test_the_option_table_is_the_one_compiled_in():
    rows = firmware_args.describe(built("armfw"))
    assert [r["name"] for r in rows] == [r["name"] for r in firmware_args.table_rows()]
    for r in rows:
        assert r["target"] in ("field", "param") and r["unit"] is not None and r["help"]


def test_the_launcher_builds_argv_from_the_firmware_s_export(tmp_path):
    """A firmware that exports one more option gets it from configs/: the
    launcher has no table of its own."""
    rows = firmware_args.describe(built("armfw"))
    extra = dict(rows[0], name="rate-again", source=["rates.toml:control_hz"], flag=False)
    table = tmp_path / "table.json"
    table.write_text(json.dumps({"options": rows + [extra]}))
    fake = tmp_path / "armfw"
    fake.write_text(f"#!{sys.executable}\nprint(open({str(table)!r}).read())\n")
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    cmd = firmware_args.Firmware(fake, "linux").command(
        "udp_multicast:239.74.1.1:43113", node=1, lockstep=False, gains=config.gains("default"))
    assert cmd[cmd.index("--rate-again") + 1] == str(config.rates()["control_hz"])


def test_presets_and_overrides_reach_the_firmware():
    got = printed(*launcher_args("seed-30kg", lockstep=True))
    preset = config.gains("seed-30kg")
    assert got["kp"] == preset["p"] and got["i-clamp"] == preset["i_clamp"]
    assert got["lockstep"] == [True]


@pytest.mark.parametrize("args,line", [
    (["--rate", "0"], "armfw: --rate: 0 is refused: the range is 10..20000 Hz"),
    (["--kp", "40000"], "armfw: --kp: 40000 (joint 0) is refused: the range is 0..30000 N*m/rad"),
    (["--i-clamp", "1,4000,1"], "armfw: --i-clamp: 4000 (joint 1) is refused: the range is "
                                "0..3276 N*m, at most the joint's effort limit"),
    (["--rate", "10", "--status-hz", "20"], "armfw: configuration refused: status_hz above rate_hz"),
    (["--joint-min", "1,0,0", "--joint-max", "0,0,0"],
     "armfw: configuration refused: joint_min (joint 0) above joint_max"),
    (["--links", "1,1,2,4"], "armfw: --links: expected 1 or 3 comma-separated numbers"),
])
def test_bad_configuration_gets_one_line_and_exit_2(args, line):
    r = armfw("--print-config", *args)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.splitlines()[0].startswith(line), r.stderr


def test_help_prints_the_core_s_limits():
    text = armfw("--help").stdout
    for row in firmware_args.describe(built("armfw")):
        assert (f"--[no-]{row['name']}" if row["flag"] else f"--{row['name']} V") in text
    lim = fwcore.param_limits()["p"]
    assert (lim.min, lim.max, lim.unit) == (0.0, 30000.0, "N*m/rad")
    assert f"range 0..30000 {lim.unit}" in text


def test_the_host_checks_parameters_against_the_firmware_table():
    assert client.param_value_q16("p", 30000.0) == 30000 * 65536
    with pytest.raises(ArmhilError, match=r"p must be within 0\.\.30000 N\*m/rad, got 30001"):
        client.param_value_q16("p", 30001.0)
    with pytest.raises(ArmhilError, match=r"max_speed must be within 0\.0099\d*\.\.20 rad/s"):
        client.param_value_q16("max_speed", 0.001)
    for name, lim in fwcore.param_limits().items():
        assert client.param_value_q16(name, lim.max) == round(lim.max * 65536)
        with pytest.raises(ArmhilError):
            client.param_value_q16(name, lim.max + 1.0)


def test_startup_timeout_is_read_from_bus_toml():
    import tomllib

    from armhil.launch.stack import startup_timeout_s
    with open(config.CONFIG_DIR / "bus.toml", "rb") as f:
        assert startup_timeout_s() == float(tomllib.load(f)["startup_timeout_s"])


@pytest.mark.parametrize("value", [None, "soon", 0, -1, True, 1e6])
def test_a_bad_startup_timeout_is_refused_with_the_key(monkeypatch, value):
    from armhil.launch import stack
    monkeypatch.setattr(stack.config, "bus", lambda: {} if value is None else {"startup_timeout_s": value})
    with pytest.raises(ArmhilError, match="configs/bus.toml: startup_timeout_s must be"):
        stack.startup_timeout_s()
