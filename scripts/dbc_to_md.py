#!/usr/bin/env python3
"""Write the protocol document (Markdown) from the DBC.

    scripts/dbc_to_md.py [dbc/arm.dbc] [-o dbc/PROTOCOL.md]

`make protocol-doc` runs it; tests/protocol/test_protocol_doc.py fails while the
checked-in dbc/PROTOCOL.md differs from what this writes. Only cantools is
needed, so the output depends on nothing but the DBC and this script.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from pathlib import Path

import cantools

ROOT = Path(__file__).resolve().parents[1]


def cell(text) -> str:
    """Text for a Markdown table cell."""
    if text is None or text == "":
        return ""
    return str(text).replace("\\", "\\\\").replace("|", "\\|").replace("\n", " ").strip()


def num(x) -> str:
    if x is None:
        return ""
    if float(x) == int(x) and abs(x) < 1e15:
        return str(int(x))
    return f"{x:.12g}"


def scale_text(x) -> str:
    """The scale, and as 2^-k where it is one (the Q formats of the wire)."""
    text = num(x)
    if x and x < 1:
        k = -math.log2(x)
        if k == int(k) and k >= 8:
            text += f" (2^-{int(k)})"
    return text


def database_comment(dbc_text: str) -> str | None:
    """The DBC's database-level CM_ (cantools keeps only node, message and signal comments)."""
    m = re.search(r'^CM_\s+"((?:[^"\\]|\\.)*)"\s*;', dbc_text, re.M)
    return m.group(1) if m else None


def hex_id(frame_id: int, extended: bool) -> str:
    return f"0x{frame_id:08X}" if extended else f"0x{frame_id:03X}"


def cycle(m) -> str:
    return f"{num(m.cycle_time)} ms" if m.cycle_time else "event"


def receivers(m) -> list[str]:
    got = set(getattr(m, "receivers", set()) or set())
    for s in m.signals:
        got.update(s.receivers)
    return sorted(got)


def anchor(text: str) -> str:
    """GitHub's heading anchor: lower case, spaces to dashes, punctuation dropped."""
    return "".join(c for c in text.lower().replace(" ", "-") if c.isalnum() or c in "-_")


def signal_name(s) -> str:
    if s.is_multiplexer:
        return f"{s.name} (multiplexer)"
    if s.multiplexer_ids:
        return f"{s.name} (when {s.multiplexer_signal} = {', '.join(map(str, s.multiplexer_ids))})"
    return s.name


def render(db, source: str, comment: str | None = None) -> str:
    msgs = sorted(db.messages, key=lambda m: m.frame_id)
    out = [
        "# armhil CAN protocol",
        "",
        f"<!-- Generated from {source} by scripts/dbc_to_md.py. Do not edit: "
        "change the DBC and run `make protocol-doc`. -->",
        "",
        f"Generated from `{source}` (the protocol's single source of truth) by "
        "`scripts/dbc_to_md.py`; regenerate with `make protocol-doc`.",
        "",
    ]
    if comment:
        out += [f"> {comment}", ""]
    if db.version:
        out += [f"DBC version: `{db.version}`. Classical CAN, "
                + ("11-bit ids" if not any(m.is_extended_frame for m in msgs) else "11- and 29-bit ids")
                + ". Signals are little-endian (Intel) unless marked big-endian; "
                "start bits are DBC start bits (the least significant bit for little-endian).", ""]

    node_bits = int(db.dbc.attributes["NodeIdBits"].value)   # the DBC's node-id rule
    node_mask = (1 << node_bits) - 1
    out += [
        "## Node ids",
        "",
        f"Several arms share one bus. Each message has a **base id** (below, its low {node_bits} bits "
        "zero); on the wire",
        "",
        f"    arbitration id = base id | node id        (node id 0..{node_mask} in the low {node_bits} bits,"
        " the DBC's network attribute NodeIdBits)",
        "",
        f"so `ENCODER_FEEDBACK` (base 0x010) of node 1 is 0x011, of node 2 is 0x012. A receiver "
        f"takes the node from `id & 0x{node_mask:X}` and the message from `id & ~0x{node_mask:X}`. "
        f"Lower ids win arbitration, and because every base id is a multiple of {node_mask + 1} the node id "
        "never reorders two messages: all nodes' e-stops come before any node's control-loop "
        "frames, those before any command, those before answers and telemetry.",
        "",
    ]
    clash = [m.name for m in msgs if not m.is_extended_frame and m.frame_id & node_mask]
    if clash:
        out += [f"**Warning**: base ids with node bits set: {', '.join(clash)}.", ""]

    out += ["## Nodes", "", "| node | sends | receives | comment |", "|---|---|---|---|"]
    for n in db.nodes:
        sends = [m.name for m in msgs if n.name in m.senders]
        gets = [m.name for m in msgs if n.name in receivers(m)]
        out.append(f"| {n.name} | {cell(', '.join(sends))} | {cell(', '.join(gets))} | {cell(n.comment)} |")
    out.append("")

    out += ["## Messages", "",
            "| base id | name | sender | receivers | cycle | length | comment |",
            "|---|---|---|---|---|---|---|"]
    for m in msgs:
        name = f"[{m.name}](#{anchor(hex_id(m.frame_id, m.is_extended_frame) + ' ' + m.name)})"
        out.append(f"| {hex_id(m.frame_id, m.is_extended_frame)} | {name} | {cell(', '.join(m.senders))} "
                   f"| {cell(', '.join(receivers(m)))} | {cycle(m)} | {m.length} | {cell(m.comment)} |")
    out.append("")
    out += ["Cycle times are the DBC's `GenMsgCycleTime`; \"event\" messages have none and are "
            "sent when something happens.", ""]

    for m in msgs:
        out += [f"### {hex_id(m.frame_id, m.is_extended_frame)} {m.name}", ""]
        if m.comment:
            out += [cell(m.comment), ""]
        out += [f"Sender {', '.join(m.senders) or '-'}; receivers {', '.join(receivers(m)) or '-'}; "
                f"{m.length} bytes; {cycle(m)}"
                + ("; extended id" if m.is_extended_frame else "") + ".", ""]
        out += ["| signal | start bit | length | sign | scale | offset | min..max | unit | receivers "
                "| comment | values |",
                "|---|---|---|---|---|---|---|---|---|---|---|"]
        for s in sorted(m.signals, key=lambda s: s.start):
            start = num(s.start) + (" (big-endian)" if s.byte_order == "big_endian" else "")
            sign = "float" if s.is_float else ("signed" if s.is_signed else "unsigned")
            rng = f"{num(s.minimum)}..{num(s.maximum)}" if s.minimum is not None or s.maximum is not None else ""
            values = ""
            if s.choices:
                values = ", ".join(f"{int(v)} {name}" for v, name in
                                   sorted(s.choices.items(), key=lambda kv: int(kv[0])))
            out.append(f"| {cell(signal_name(s))} "
                       f"| {start} | {s.length} | {sign} | {scale_text(s.scale)} | {num(s.offset)} | {rng} "
                       f"| {cell(s.unit)} | {cell(', '.join(s.receivers))} | {cell(s.comment)} | {cell(values)} |")
        out.append("")

    tables = [(m, s) for m in msgs for s in sorted(m.signals, key=lambda s: s.start) if s.choices]
    out += ["## Value tables", "",
            "States, faults, reasons and codes. The numbers are frozen: the firmware's C enums use "
            "the same values.", ""]
    for m, s in tables:
        out += [f"### {m.name}.{s.name}", "", "| value | name |", "|---|---|"]
        for v, name in sorted(s.choices.items(), key=lambda kv: int(kv[0])):
            out.append(f"| {int(v)} | {cell(name)} |")
        out.append("")
    return "\n".join(out).rstrip() + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("dbc", nargs="?", default=str(ROOT / "dbc" / "arm.dbc"))
    p.add_argument("-o", "--output", help="write here instead of stdout")
    args = p.parse_args(argv)
    try:
        db = cantools.database.load_file(args.dbc)
    except (OSError, cantools.database.UnsupportedDatabaseFormatError) as e:
        print(f"dbc_to_md: cannot load {args.dbc}: {e}", file=sys.stderr)
        return 2
    dbc = Path(args.dbc).resolve()
    source = dbc.relative_to(ROOT).as_posix() if dbc.is_relative_to(ROOT) else dbc.name
    text = render(db, source, database_comment(Path(args.dbc).read_text(errors="replace")))
    if args.output:
        Path(args.output).write_text(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
