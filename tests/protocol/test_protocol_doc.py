"""The DBC as a protocol definition: it loads cleanly in the cantools CLI,
every message has a sender, every cyclic one a cycle time, ids are ordered
by priority class, and the generated dbc/PROTOCOL.md is up to date."""

from __future__ import annotations

import subprocess
import sys

import cantools
import pytest

from helpers import ROOT

pytestmark = pytest.mark.unit

DBC = ROOT / "dbc" / "arm.dbc"
DOC = ROOT / "dbc" / "PROTOCOL.md"
DB = cantools.database.load_file(str(DBC))
NODE_MASK = 0x00F

# Send type, which the DBC does not carry (no GenMsgSendType): cyclic messages
# must have a GenMsgCycleTime and events must not, or the bus-load
# computation would be wrong. A new message must be added to one of the two.
CYCLIC = {"ENCODER_FEEDBACK", "TORQUE_SETPOINT", "SETPOINT_TRACE", "FW_STATUS", "FW_COUNTERS",
          "PLANT_EE", "PLANT_STATUS"}
EVENT = {"ESTOP", "JOINT_TARGET", "CART_GOAL", "COMMAND", "PARAM_SET", "PARAM_GET",
         "GOAL_STATUS", "PARAM_ACK", "COMMAND_ACK"}

# Priority classes, highest first; everything not named is answers/telemetry.
CLASSES = [("e-stop", {"ESTOP"}),
           ("control loop", {"ENCODER_FEEDBACK", "TORQUE_SETPOINT"}),
           ("commands", {"JOINT_TARGET", "CART_GOAL", "COMMAND", "PARAM_SET", "PARAM_GET"})]


def test_cantools_dump_runs_cleanly():
    r = subprocess.run([sys.executable, "-m", "cantools", "dump", str(DBC)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""
    for m in DB.messages:
        assert f"Name:           {m.name}" in r.stdout


def test_generated_protocol_doc_is_up_to_date(tmp_path):
    fresh = tmp_path / "PROTOCOL.md"
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "dbc_to_md.py"), str(DBC),
                        "-o", str(fresh)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert DOC.exists(), "dbc/PROTOCOL.md is missing: run `make protocol-doc` and check it in"
    assert DOC.read_text() == fresh.read_text(), (
        "dbc/PROTOCOL.md is stale (dbc/arm.dbc or scripts/dbc_to_md.py changed): "
        "run `make protocol-doc` and check the result in")


def test_protocol_doc_covers_the_dbc():
    text = DOC.read_text()
    assert "arbitration id = base id | node id" in text
    for m in DB.messages:
        assert f"### 0x{m.frame_id:03X} {m.name}" in text
        for s in m.signals:
            assert f"| {s.name} |" in text or f"| {s.name} (" in text
            if s.choices:
                assert f"### {m.name}.{s.name}" in text


@pytest.mark.parametrize("msg", DB.messages, ids=lambda m: m.name)
def test_message_has_sender_and_send_type(msg):
    assert msg.senders, f"{msg.name} has no sender"
    assert set(msg.senders) <= {n.name for n in DB.nodes}
    assert (msg.name in CYCLIC) != (msg.name in EVENT), \
        f"{msg.name}: add it to CYCLIC or EVENT in {__file__}"
    if msg.name in CYCLIC:
        assert msg.cycle_time, f"{msg.name} is cyclic but has no GenMsgCycleTime"
    else:
        assert not msg.cycle_time, f"{msg.name} is an event but has a GenMsgCycleTime"


def test_base_ids_leave_the_node_bits_free():
    for m in DB.messages:
        assert not m.is_extended_frame, f"{m.name}: the protocol uses 11-bit ids"
        assert m.frame_id & NODE_MASK == 0, f"{m.name}: base id 0x{m.frame_id:03X} uses node bits"
    bases = [m.frame_id for m in DB.messages]
    assert len(bases) == len(set(bases))


def test_ids_ordered_by_priority_class():
    names = {m.name for m in DB.messages}
    classes = [(label, members) for label, members in CLASSES]
    named = set().union(*(members for _, members in classes))
    assert named <= names, f"not in the DBC: {named - names}"
    classes.append(("answers/telemetry", names - named))
    by_name = {m.name: m.frame_id for m in DB.messages}
    for (hi_label, hi), (lo_label, lo) in zip(classes, classes[1:]):
        # with any node ids: the highest id of the higher class (node 15)
        # still beats the lowest of the next class (node 0)
        worst_hi = max(by_name[n] for n in hi) | NODE_MASK
        best_lo = min(by_name[n] for n in lo)
        assert worst_hi < best_lo, (f"{hi_label} ({', '.join(sorted(hi))}) must all have lower ids "
                                    f"than {lo_label} ({', '.join(sorted(lo))})")
