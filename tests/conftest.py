"""Shared fixtures. The engine cache lives in the user's cache folder, so compiled loops are
reused between test sessions (set ROTORLAB_CACHE_DIR to isolate)."""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, settings

os.environ.setdefault("MPLBACKEND", "Agg")

settings.register_profile(
    "ci",
    max_examples=40,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile("dev", max_examples=60, deadline=None)
settings.load_profile("ci" if os.environ.get("CI") else "dev")


@pytest.fixture(scope="session")
def crazyflie():
    from rotorlab.vehicles import load_vehicle

    return load_vehicle("crazyflie")


@pytest.fixture(scope="session")
def step_scenario():
    import rotorlab as rl

    return rl.load_scenario("beuchat-step")
