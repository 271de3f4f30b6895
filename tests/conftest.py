"""Fixtures shared by the test modules."""

import pytest

from mjdrive.models.engine_map import load_engine_map
from mjdrive.models.params import load_vehicle


@pytest.fixture(scope="module")
def vehicle():
    """(the sedan's nominal parameters, its engine map)."""
    params = load_vehicle("sedan")
    return params, load_engine_map(params.powertrain)
