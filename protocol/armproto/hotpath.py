"""Which hot-path optimisations are switched off: a benchmark switch.

ARMHIL_OLD_PATHS=name,name,... makes each named part take the library path
it replaced, so `make bench-ablation` can measure what every optimisation
buys side by side in one run. Normal use never sets it. Names:

  codec         armproto.dbc.decode and the plant: cantools per frame instead
                of armproto.codec's precomputed codecs
  host_bus      armproto.bus.open_bus: python-can's own udp_multicast bus
                (receive, send, and armproto.dbc.frames() through recv())
                instead of FastUdpMulticastBus
  affinity      armhil.stack: lockstep firmware and plant left to the
                scheduler instead of sharing one CPU
  plant_socket  the plant: python-can's bus.send/bus.recv instead of its own
                socket path (sim_bridge.bridge)
  plant_filter  the plant (and any Python bus opened with can_filters): no
                kernel (BPF) id filter on its socket
  plant_numpy   the plant: numpy per tick for torques and joint angles
  plant_gc      the plant, real time and paced: no gc.freeze() before the loop
  plant_rt_wait the plant, real time: wait on the socket for each torque frame
                instead of sleeping (and polling the last 100 us) to the deadline
  fw_filter     the firmware: no kernel (BPF) filter, own frames dropped in
                user space (firmware/port/linux/can_udpmc.c reads this too)
  fw_mmsg       the firmware: one recvfrom/send per frame instead of
                recvmmsg/sendmmsg batches (can_udpmc.c)
"""

from __future__ import annotations

import os

NAMES = ("codec", "host_bus", "affinity", "plant_socket", "plant_filter", "plant_numpy", "plant_gc", "plant_rt_wait",
         "fw_filter", "fw_mmsg")
ENV = "ARMHIL_OLD_PATHS"


def old(name: str) -> bool:
    """True when ARMHIL_OLD_PATHS names this optimisation (or says "all")."""
    if name not in NAMES:
        raise ValueError(f"unknown hot path {name!r} (known: {', '.join(NAMES)})")
    names = {n.strip() for n in os.environ.get(ENV, "").split(",")}
    return name in names or "all" in names
