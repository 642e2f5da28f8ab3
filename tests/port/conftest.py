"""Fixtures for the Linux port's CAN link tests: the builds come from make
(mk/port.mk), so a test never runs a stale binary."""

from __future__ import annotations

import ctypes
import subprocess

import pytest

from port_helpers import CODEC_LIB, PROBE, PROBE_ASAN, ROOT, FwCanFrame


@pytest.fixture(scope="session")
def port_builds():
    """Builds the probes and the codec library (cheap when up to date)."""
    rel = [str(p.relative_to(ROOT)) for p in (PROBE, PROBE_ASAN, CODEC_LIB)]
    r = subprocess.run(["make", "-s", *rel], cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        pytest.fail(f"make {' '.join(rel)} failed:\n{r.stdout}{r.stderr}")
    return PROBE


@pytest.fixture(scope="session")
def codec(port_builds):
    lib = ctypes.CDLL(str(CODEC_LIB))
    lib.fw_pycan_decode.argtypes = [ctypes.c_char_p, ctypes.c_size_t, ctypes.POINTER(FwCanFrame)]
    lib.fw_pycan_decode.restype = ctypes.c_int
    lib.fw_pycan_encode.argtypes = [ctypes.POINTER(FwCanFrame), ctypes.c_double,
                                    ctypes.c_char_p, ctypes.c_size_t]
    lib.fw_pycan_encode.restype = ctypes.c_int
    lib.fw_pycan_strerror.argtypes = [ctypes.c_int]
    lib.fw_pycan_strerror.restype = ctypes.c_char_p
    return lib
