"""Vehicles: presets, M_layout (S2 eq. 2.17), and every refused input with its message."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rotorlab.vehicles import Vehicle, VehicleError, list_presets, load_vehicle, pack_vehicle
from rotorlab.vehicles.kernel import R_C, R_X, R_Y, VP_JINV, VP_MASS, rotor_field
from rotorlab.vehicles.model import vehicle_from_dict

QUAD = {
    "mass_kg": 1.0,
    "inertia_kg_m2": [[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.02]],
    "rotor_x_m": [0.1, -0.1, -0.1, 0.1],
    "rotor_y_m": [-0.1, -0.1, 0.1, 0.1],
    "rotor_c_m": [-0.01, 0.01, -0.01, 0.01],
    "thrust_max_N": 5.0,
}


def make(**changes):
    data = {**QUAD, **changes}
    return Vehicle.model_validate(data)


def test_presets_load_and_are_listed():
    names = list_presets()
    for required in ("crazyflie", "dfall-template", "malkow", "aboudonia", "hexa-x", "octo-x"):
        assert required in names
    import warnings

    from rotorlab.vehicles.model import InertiaWarning

    for name in names:
        with warnings.catch_warnings(record=True) as heard:
            warnings.simplefilter("always")
            v = load_vehicle(name)
        assert v.n_rotors >= 4
        assert v.source, f"preset {name} must state its source"
        # only a published vehicle that says so (RotorPy's Crazyflie) warns of its inertia
        warned = [w for w in heard if issubclass(w.category, InertiaWarning)]
        assert bool(warned) == (v.inertia_check == "warn") == bool(v.inertia_violation), name


def test_crazyflie_values_from_seed_notes(crazyflie):
    assert crazyflie.mass_kg == 0.032
    assert crazyflie.J[1, 2] == pytest.approx(1.80e-6)
    b = 0.046 / math.sqrt(2)
    np.testing.assert_allclose(crazyflie.rotor_x_m, np.array([1, -1, -1, 1]) * b)
    np.testing.assert_allclose(crazyflie.rotor_y_m, np.array([-1, -1, 1, 1]) * b)
    np.testing.assert_allclose(crazyflie.rotor_c_m, np.array([-1, 1, -1, 1]) * 0.00596)
    assert max(crazyflie.thrust_max_N) == 0.1597


def test_m_layout_rows(crazyflie):
    M = crazyflie.M_layout
    assert M.shape == (4, 4)
    np.testing.assert_array_equal(M[0], 1.0)
    np.testing.assert_allclose(M[1], crazyflie.rotor_y_m)
    np.testing.assert_allclose(M[2], -np.asarray(crazyflie.rotor_x_m))
    np.testing.assert_allclose(M[3], crazyflie.rotor_c_m)


def test_malkow_layout_reproduces_s0_eq2():
    """S0 eq. (2) with f_i = b Ω_i²: τx = bl(Ω4² − Ω2²), τy = bl(Ω3² − Ω1²), τz = d(...)."""
    v = load_vehicle("malkow")
    b, d, l = 1.0, 0.6, 0.5
    omega2 = np.array([1.3, 0.7, 2.1, 1.9])
    u = v.M_layout @ (b * omega2)
    expected = [
        b * omega2.sum(),
        b * l * (omega2[3] - omega2[1]),
        b * l * (omega2[2] - omega2[0]),
        d * (omega2[1] + omega2[3] - omega2[0] - omega2[2]),
    ]
    np.testing.assert_allclose(u, expected, rtol=1e-12)


def test_aboudonia_layout_reproduces_s3_matrix():
    """The matrix below S3 eq. (19): rows [1 1 1 1; 0 −l 0 l; −l 0 l 0; −d/b d/b −d/b d/b]."""
    v = load_vehicle("aboudonia")
    la, b, d = 0.2, 2.55e-5, 0.64e-6
    expected = np.array(
        [[1, 1, 1, 1], [0, -la, 0, la], [-la, 0, la, 0], [-d / b, d / b, -d / b, d / b]]
    )
    np.testing.assert_allclose(v.M_layout, expected, rtol=1e-12, atol=1e-15)


def test_pack_layout(crazyflie):
    vp = pack_vehicle(crazyflie)
    assert vp[VP_MASS] == crazyflie.mass_kg
    np.testing.assert_allclose(vp[VP_JINV : VP_JINV + 9].reshape(3, 3), crazyflie.J_inv)
    np.testing.assert_allclose(vp[rotor_field(R_X, 4)], crazyflie.rotor_x_m)
    np.testing.assert_allclose(vp[rotor_field(R_Y, 4)], crazyflie.rotor_y_m)
    np.testing.assert_allclose(vp[rotor_field(R_C, 4)], crazyflie.rotor_c_m)


def test_vehicle_is_frozen(crazyflie):
    with pytest.raises(Exception, match="frozen"):
        crazyflie.mass_kg = 1.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"mass_kg": 0.0}, r"mass_kg: Input should be greater than or equal to 0.000001"),
        ({"mass_kg": -1.0}, r"mass_kg: Input should be greater than or equal to 0.000001"),
        ({"mass_kg": float("nan")}, r"mass_kg: Input should be a finite number"),
        ({"mass_kg": float("inf")}, r"mass_kg: Input should be a finite number"),
        ({"mass_kg": "heavy"}, r"mass_kg: Input should be a valid number"),
        (
            {"inertia_kg_m2": [[0.01, 0.001, 0], [0, 0.01, 0], [0, 0, 0.02]]},
            r"symmetric",
        ),
        (
            {"inertia_kg_m2": [[0.01, 0.02, 0], [0.02, 0.01, 0], [0, 0, 0.02]]},
            r"positive definite",
        ),
        (
            {"inertia_kg_m2": [[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.05]]},
            r"triangle inequality",
        ),
        ({"thrust_min_N": 6.0}, r"rotor 1: thrust_min_N = 6.0 must be < thrust_max_N = 5.0"),
        (
            {"thrust_min_N": -1.0, "motor_model": "rotor-speed", "rotor_b_N_s2": 1e-8},
            r"thrust_min_N = -1 N: a rotor that pulls .* needs motor_model = 'thrust'",
        ),
        ({"motor_tau_s": -0.01}, r"motor_tau_s.0: Input should be greater than or equal to 0"),
        (
            {"rotor_y_m": [0.0, 0.0, 0.0, 0.0]},
            r"allocation matrix M_layout of rank 3 < 4",
        ),
        (
            {"rotor_x_m": [0.1, -0.1, 0.0], "rotor_y_m": [0, 0, 0.1], "rotor_c_m": [0, 0, 0]},
            r"at least 4 rotors",
        ),
        ({"rotor_c_m": [0.01, 0.01]}, r"rotor_c_m has 2 entries, but rotor_x_m 4, rotor_y_m 4"),
        ({"colour": "red"}, r"colour: unknown key"),
    ],
)
def test_bad_vehicle_refused_with_message(changes, message):
    from pydantic import ValidationError

    from rotorlab.vehicles.model import format_validation_error

    with pytest.raises(ValidationError) as info:
        make(**changes)
    assert __import__("re").search(message, format_validation_error(info.value)), (
        format_validation_error(info.value)
    )


def test_user_vehicle_from_toml(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(
        'name = "mine"\nmass_kg = 1.0\ninertia_kg_m2 = [[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.02]]\n'
        "rotor_x_m = [0.1, -0.1, -0.1, 0.1]\nrotor_y_m = [-0.1, -0.1, 0.1, 0.1]\n"
        "rotor_c_m = [-0.01, 0.01, -0.01, 0.01]\nthrust_max_N = 5.0\n"
    )
    v = load_vehicle(path)
    assert v.name == "mine" and v.n_rotors == 4


def test_bad_vehicle_file_names_the_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("mass_kg = -2\n")
    with pytest.raises(VehicleError, match=r"bad.toml: .*mass_kg"):
        load_vehicle(path)


def test_unknown_preset():
    with pytest.raises(VehicleError, match="unknown vehicle preset 'nope'; presets: aboudonia"):
        load_vehicle("nope")


def test_inertia_check_warn_accepts_a_slight_violation_and_records_it():
    """RotorPy's Crazyflie breaks Izz ≤ Ixx + Iyy by about 1 %: refused by default, flown
    with inertia_check = "warn", and the result says so."""
    import rotorlab as rl
    from rotorlab.vehicles.model import InertiaWarning

    J = [[1.43e-5, 0, 0], [0, 1.43e-5, 0], [0, 0, 2.89e-5]]
    with pytest.raises(VehicleError, match=r"triangle inequality.*inertia_check = 'warn'"):
        vehicle_from_dict({**QUAD, "inertia_kg_m2": J})
    with pytest.warns(InertiaWarning, match="by 1 %"):
        v = vehicle_from_dict({**QUAD, "inertia_kg_m2": J, "inertia_check": "warn"})
    assert "I1 + I2" in v.inertia_violation
    scn = rl.load_scenario("beuchat-step").with_changes(duration_s=0.1)
    with pytest.warns(InertiaWarning):
        scn = scn.with_changes(**{"vehicle.inertia_kg_m2": J, "vehicle.inertia_check": "warn"})
        res = rl.simulate(scn)
    assert "by 1 %" in res.dataset.attrs["inertia_violation"]
    assert res.scenario["vehicle"]["inertia_check"] == "warn"


def test_rotor_drag_coefficient_must_agree_with_rotor_c():
    base = {**QUAD, "rotor_b_N_s2": 2.0e-8}
    c = abs(QUAD["rotor_c_m"][0])
    v = vehicle_from_dict({**base, "rotor_d_N_m_s2": c * 2.0e-8})
    assert v.rotor_d_N_m_s2 == pytest.approx(c * 2.0e-8)
    with pytest.raises(
        VehicleError, match=r"rotor 1: rotor_c_m = .* disagrees with rotor_d_N_m_s2"
    ):
        vehicle_from_dict({**base, "rotor_d_N_m_s2": 2 * c * 2.0e-8})
    with pytest.raises(VehicleError, match="rotor_d_N_m_s2 needs rotor_b_N_s2"):
        vehicle_from_dict({**QUAD, "rotor_d_N_m_s2": 1e-10})
