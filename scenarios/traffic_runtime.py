"""Other vehicles in a run: kinematic traffic, the forward radar that sees it, and its records.

The runner calls `build_traffic(scenario, ...)`; it returns None for a scenario without
traffic (an empty `[traffic]` table).
"""

from __future__ import annotations

from typing import Any

from scenarios.config import ScenarioError


def build_traffic(scenario: dict[str, Any], *, road, lane, plant, rng):
    if not scenario["traffic"]:
        return None
    raise ScenarioError("scenario: '[traffic]' is not supported by this version of mjdrive")
