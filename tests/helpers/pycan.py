"""python-can messages as values a test can compare."""

from __future__ import annotations

import can


def fields(m: can.Message) -> tuple:
    """Every field of a message but its timestamp."""
    return (m.arbitration_id, m.is_extended_id, m.is_remote_frame, m.is_error_frame, m.channel,
            m.dlc, bytes(m.data), m.is_fd, m.bitrate_switch, m.error_state_indicator, m.is_rx)
