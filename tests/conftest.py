"""Shared fixtures. The engine cache lives in the user's cache folder, so compiled loops are
reused between test sessions (set ROTORLAB_CACHE_DIR to isolate)."""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, settings

os.environ.setdefault("MPLBACKEND", "Agg")
# progress lines on a pipe (rotorlab.progress) every hour: a test's output stays what its run
# printed (the progress tests set their own interval)
os.environ.setdefault("ROTORLAB_PROGRESS_EVERY_S", "3600")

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


COMPILE_HEAVY = (
    "tests/test_disturbances.py::test_gust_scenario_deterministic_batch_vs_single_and_drivers",
    "tests/test_disturbances.py::test_rotor_speed_hover_and_flight",
    "tests/test_sensors.py::test_estimate_better_than_raw_noise_and_gyro_noise_level",
    "tests/test_sensors.py::test_truth_switch_and_seed_dependence",
    "tests/test_sensors.py::test_batch_vs_single_and_drivers_with_noise",
    "tests/test_sensors.py::test_sensor_noise_independent_of_wind_stream",
    "tests/test_engine.py::test_flip_through_90_deg_pitch",
    "tests/test_engine.py::test_nan_command_stops_with_status",
    "tests/test_decoupled_pid.py::test_nlpid_with_unit_gains_is_the_lpid",
    "tests/test_blocks.py::test_effectiveness_acts_on_thrust_and_the_rotor_spins_as_commanded",
    "tests/test_blocks.py::test_users_blocks_from_entry_point_fly_from_toml",
    "tests/test_blocks.py::test_initial_quaternion_and_rotor_speeds",
    "tests/test_feedback_linearization.py::test_printed_reference_lag_matches_the_linear_closed_loop",
    "tests/test_analysis.py::test_lqr_flies_the_step",
    "tests/test_outputs_and_errors.py::test_singular_start_of_the_euler_plant",
    "tests/test_paper_models.py::test_malkow_plant_flies_in_the_engine",
)
"""Tests that each compile a block combination of their own (60-120 s apiece on a cold 2-core
machine, measured with ``--durations``): they run in the slow step (``-m slow``, also in
``.ci/run``) so the default suite stays near 10 minutes. They come back when compiling a loop
gets cheap."""


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.nodeid.split("[")[0] in COMPILE_HEAVY:
            item.add_marker(pytest.mark.slow)
