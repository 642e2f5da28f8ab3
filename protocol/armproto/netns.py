"""A private network namespace for the process that calls enter(): the bus of
every trial lives where only loopback exists, so python-can's udp_multicast
(and the firmware's) can reach nothing but the processes of that trial.

What scripts/armhil-ns does for a shell command, done from inside a fresh
Python process: unshare(CLONE_NEWNET) as root, unshare(CLONE_NEWUSER |
CLONE_NEWNET) with a one-uid map otherwise (as `unshare -rn`), then
loopback up with multicast and the route 224.0.0.0/4 on it (`ip`, run as a
child, so it acts inside the new namespace). Afterwards the isolation guard
(armproto.netguard) must find no interface but loopback, or enter() raises.

The kernel moves only the calling thread, and refuses a user namespace to a
process with threads, so enter() belongs at the very start of a process: a
pool worker's initializer, or the first line of `python -m armtune.trial`.
Children started afterwards (build/armfw) inherit the namespace.
"""

from __future__ import annotations

import ctypes
import errno
import os
import subprocess
import threading

from armproto import ArmhilError
from armproto.netguard import check_isolated, interfaces_up_not_loopback

CLONE_NEWUSER = 0x10000000
CLONE_NEWNET = 0x40000000

#: The commands that make loopback carry IPv4 multicast (as scripts/armhil-ns).
LOOPBACK_SETUP = (["ip", "link", "set", "lo", "up"],
                  ["ip", "link", "set", "lo", "multicast", "on"],
                  ["ip", "route", "add", "224.0.0.0/4", "dev", "lo"])

_entered = False


class NamespaceError(ArmhilError):
    """A private network namespace could not be made (one clear line)."""


def _unshare(flags: int) -> int:
    libc = ctypes.CDLL(None, use_errno=True)
    return 0 if libc.unshare(ctypes.c_int(flags)) == 0 else ctypes.get_errno()


def _write(path: str, text: str) -> None:
    with open(path, "w") as f:
        f.write(text)


def entered() -> bool:
    """True once this process has entered its own namespace."""
    return _entered


def enter() -> None:
    """Move this process into a new network namespace whose only interface is
    loopback (with multicast); raise NamespaceError if that is impossible or
    the result is not isolated. Idempotent within a process."""
    global _entered
    if _entered:
        return
    if threading.active_count() > 1:
        raise NamespaceError("a private network namespace must be entered before any thread "
                             "starts (the kernel moves only the calling thread)")
    uid, gid = os.getuid(), os.getgid()
    err = _unshare(CLONE_NEWNET) if uid == 0 else errno.EPERM
    if err == errno.EPERM:      # not root, or root without CAP_SYS_ADMIN: a user namespace too
        err = _unshare(CLONE_NEWUSER | CLONE_NEWNET)
        if err == 0:
            _write("/proc/self/setgroups", "deny")
            _write("/proc/self/uid_map", f"0 {uid} 1")
            _write("/proc/self/gid_map", f"0 {gid} 1")
    if err != 0:
        raise NamespaceError(f"cannot create a private network namespace: {os.strerror(err)} "
                             "(needs root, or unprivileged user namespaces)")
    for cmd in LOOPBACK_SETUP:
        try:
            r = subprocess.run(cmd, capture_output=True, text=True)
        except FileNotFoundError:
            raise NamespaceError("`ip` (iproute2) is missing: it sets up loopback in the "
                                 "private namespace") from None
        if r.returncode != 0:
            raise NamespaceError(f"`{' '.join(cmd)}` failed in the private namespace: "
                                 f"{r.stderr.strip()}")
    up = interfaces_up_not_loopback()
    if up:      # cannot happen in a fresh namespace; never go on if it does
        raise NamespaceError(f"the new namespace is not isolated: {', '.join(up)} up")
    check_isolated()
    os.environ["ARMHIL_NETNS"] = "1"
    os.environ["ARMHIL_INTERFACE"] = "udp_multicast"
    _entered = True
