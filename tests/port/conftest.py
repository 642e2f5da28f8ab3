"""Fixtures for the Linux port's CAN link tests: the builds `make test` made
(mk/test.mk, port-probes) before pytest started."""

from __future__ import annotations

import ctypes

import pytest

from helpers import built
from helpers.link import CODEC_LIB, PROBE, PROBE_ASAN, FwCanFrame


@pytest.fixture(scope="session")
def port_builds():
    """The probes and the codec library."""
    for path in (PROBE, PROBE_ASAN, CODEC_LIB):
        built(path.name)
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
