"""The ready handshake between a launcher and the process it starts: the
launcher passes `--ready-fd N` (armhil.launch.children.Child.start) and waits
for one line; the process writes it once its slow start-up is done. The
firmware (firmware/port/linux/main.c) writes the same line from C."""

from __future__ import annotations

import os

LINE = b"ready\n"


def say_ready(fd: int | None) -> None:
    """Write the ready line to fd and close it; nothing when fd is None."""
    if fd is None:
        return
    try:
        os.write(fd, LINE)
    finally:
        os.close(fd)
