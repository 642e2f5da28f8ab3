"""One list of frozen numbers: every C enum that goes on the wire equals the
DBC value table of its signal (moteus error.h style)."""

from __future__ import annotations

import re

import cantools
import pytest

from helpers import ROOT

pytestmark = pytest.mark.unit

DB = cantools.database.load_file(str(ROOT / "dbc" / "arm.dbc"))
HDR = ROOT / "firmware" / "core" / "include" / "fw"


def c_enum(header: str, typedef: str, prefix: str) -> dict[int, str]:
    """{value: NAME without prefix} of `typedef enum { ... } typedef;`."""
    text = re.sub(r"/\*.*?\*/", "", (HDR / header).read_text(), flags=re.S)
    m = re.search(r"typedef enum\s*\{([^}]*)\}\s*" + typedef + r"\s*;", text)
    assert m, f"{typedef} not found in {header}"
    out = {}
    for name, value in re.findall(rf"\b{prefix}(\w+)\s*=\s*(\d+)", m.group(1)):
        assert int(value) not in out, f"{typedef}: {value} used twice"
        out[int(value)] = name
    return out


def dbc_choices(msg: str, sig: str) -> dict[int, str]:
    s = DB.get_message_by_name(msg).get_signal_by_name(sig)
    return {int(k): str(v) for k, v in s.choices.items()}


@pytest.mark.parametrize("header,typedef,prefix,msg,sig,skip", [
    ("ctrl.h", "fw_state_t", "FW_STATE_", "FW_STATUS", "FS_STATE", set()),
    ("ctrl.h", "fw_fault_t", "FW_FAULT_", "FW_STATUS", "FS_FAULT", set()),
    ("ctrl.h", "fw_goal_status_t", "FW_GOAL_", "GOAL_STATUS", "GS_STATUS", set()),
    ("params.h", "fw_param_t", "FW_PARAM_", "PARAM_SET", "PS_PARAM", {"COUNT"}),
    ("params.h", "fw_param_t", "FW_PARAM_", "PARAM_GET", "PG_PARAM", {"COUNT"}),
    ("ctrl.h", "fw_cmd_result_t", "FW_CMD_", "COMMAND_ACK", "CA_RESULT", set()),
    ("kin.h", "fw_kin_reason_t", "FW_KIN_", "GOAL_STATUS", "GS_REASON", {"OK"}),
])
def test_c_enum_equals_dbc_value_table(header, typedef, prefix, msg, sig, skip):
    c = {k: v for k, v in c_enum(header, typedef, prefix).items() if v not in skip}
    d = dbc_choices(msg, sig)
    assert c, typedef
    for k, name in c.items():
        assert d.get(k) == name, f"{prefix}{name} = {k}: DBC {msg}.{sig} says {d.get(k)!r}"
    if not skip:
        assert set(d) == set(c), f"{msg}.{sig} has values the C enum lacks: {set(d) - set(c)}"


def test_extra_goal_reasons():
    text = (HDR / "ctrl.h").read_text()
    d = dbc_choices("GOAL_STATUS", "GS_REASON")
    found = re.findall(r"#define FW_REASON_(\w+)\s+(\d+)u", text)
    assert found
    for name, value in found:
        assert d[int(value)] == name


def test_param_results_and_commands():
    res = c_enum("params.h", "fw_param_result_t", "FW_PARAM_")
    assert dbc_choices("PARAM_ACK", "PA_RESULT") == {
        k: ("UNKNOWN_PARAM" if v == "UNKNOWN" else v) for k, v in res.items()}
    cmds = c_enum("ctrl.h", "fw_cmd_t", "FW_CMD_")
    assert dbc_choices("COMMAND", "CMD_CODE") == {k: v for k, v in cmds.items() if k != 0}
    assert dbc_choices("COMMAND_ACK", "CA_CODE") == {
        k: ("ESTOP" if v == "ESTOP_ACK" else v) for k, v in cmds.items()}
