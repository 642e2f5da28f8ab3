from __future__ import annotations

import pytest


@pytest.fixture
def lockstep_stack(make_stack):
    """Firmware + plant in lockstep on a fresh group, and a host bus on it."""
    return make_stack(lockstep=True)
