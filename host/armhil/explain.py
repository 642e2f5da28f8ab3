"""What the firmware's states and faults mean to a user, and the way out of
each: the words `make run`, armctl and the monitor print. The names come from
the DBC's value tables (armproto); the thresholds from configs/rates.toml."""

from __future__ import annotations

from armproto import config

#: The command line that leaves each state for ENABLED (None: already there).
WAY_OUT = {
    "BOOT": "wait for the plant: the firmware has had no encoder frame yet (is the plant running on this bus?)",
    "IDLE": "armctl enable",
    "ENABLED": None,
    "FAULT": "armctl clear, then armctl enable",
    "ESTOP": "armctl clear, then armctl enable",
}


def fault_text(fault: str) -> str:
    """One sentence: what the watchdog saw, with its threshold."""
    r = config.rates()
    s = r.get("safety", {})
    texts = {
        "NONE": "no fault",
        "ENCODER_TIMEOUT": f"no encoder frame for {r['encoder_timeout_ms']} ms (real time): "
                           "the plant stopped sending or fell far behind",
        "ENCODER_SEQUENCE": "encoder ticks repeated, out of order or restarted "
                            f"({s.get('encoder_stale_frames', '?')} stale in a row), or lockstep skipped a tick",
        "ENCODER_JUMP": f"a joint moved more than {s.get('encoder_jump_rad', '?')} rad in one tick "
                        "(faster than physically plausible)",
        "FOLLOWING_ERROR": f"a joint stayed more than {s.get('following_error_rad', '?')} rad from its "
                           f"set point for {s.get('following_error_ms', '?')} ms",
        "JOINT_LIMIT": f"a joint went beyond its limit by more than {s.get('joint_limit_margin_rad', '?')} rad",
        "TORQUE_SATURATION": f"a joint stayed at its torque limit for {s.get('saturation_ms', '?')} ms",
        "HOST_TIMEOUT": f"streamed set points stopped for more than {s.get('host_timeout_ms', '?')} ms",
    }
    return texts.get(fault, f"fault {fault}")


def state_words(state: str, fault: str | None) -> str:
    """'FAULT (ENCODER_JUMP)' / 'IDLE'."""
    return f"{state} ({fault})" if state == "FAULT" and fault and fault != "NONE" else state


def way_out(state: str) -> str | None:
    return WAY_OUT.get(state, "armctl status shows where it is")


def not_enabled(state: str, fault: str | None) -> str:
    """Why motion was refused, and what to type."""
    out = f"the firmware is {state_words(state, fault)}, not ENABLED"
    if state == "FAULT" and fault and fault != "NONE":
        out += f": {fault_text(fault)}"
    if (w := way_out(state)) is not None:
        out += f". Way out: {w}"
    return out
