"""PlantParameters and StringGeometry: Table 1 defaults, derived quantities, validation naming the bad value."""

from __future__ import annotations

import dataclasses
import math

import pytest

from drillstring_sim.core.errors import DrillstringError, ParameterError
from drillstring_sim.core.parameters import UNITS, PlantParameters, StringGeometry

TABLE_1 = {"J_r": 2122.0, "J_b": 581.0, "k": 654.0, "c": 232.0, "c_r": 325.0, "W_ob": 97347.0,
           "R_b": 0.155, "mu_sb": 0.8, "mu_cb": 0.5, "D_v": 1e-6}


def test_defaults_are_table_1_plus_the_documented_choices():
    p = PlantParameters()
    for name, value in TABLE_1.items():
        assert getattr(p, name) == value, name
    # the values the paper omits (docs/model.md §5): c_b from the Fig. 4 steady state
    assert p.c_b == pytest.approx(10000.0 / 27.5 - 325.0, abs=0.01)
    assert p.gamma > 0 and p.v_f > 0
    assert set(PlantParameters.names()) == set(UNITS)


def test_table_3_torques_and_natural_frequencies():
    p = PlantParameters()
    # T_sb = mu_sb R_b W_ob, T_cb = mu_cb R_b W_ob (paper Table 3: 12,071 and 7,544 N·m)
    assert p.T_sb == pytest.approx(0.8 * 0.155 * 97347.0, rel=1e-12)
    assert round(p.T_sb) == 12071 and round(p.T_cb) == 7544
    # eq. 7: Omega_b = sqrt(k/J_b)/2pi = 0.169 Hz (§3.1)
    assert p.f_b_hz == pytest.approx(math.sqrt(654.0 / 581.0) / (2 * math.pi), rel=1e-12)
    assert round(p.f_b_hz, 3) == 0.169
    assert p.f_r_hz == pytest.approx(math.sqrt(654.0 / 2122.0) / (2 * math.pi), rel=1e-12)
    assert p.f_0_hz == pytest.approx(math.hypot(p.f_r_hz, p.f_b_hz), rel=1e-12)


def test_ints_become_floats_and_the_object_is_immutable():
    p = PlantParameters(J_r=2000, W_ob=0)
    assert isinstance(p.J_r, float) and p.J_r == 2000.0 and p.W_ob == 0.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.J_r = 1.0  # type: ignore[misc]


POSITIVE = ("J_r", "J_b", "k", "R_b", "D_v", "v_f")
NON_NEGATIVE = ("c", "c_r", "c_b", "W_ob", "mu_sb", "mu_cb", "gamma")


@pytest.mark.parametrize("name", POSITIVE)
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_non_positive_inertia_stiffness_radius_band_are_named(name, value):
    with pytest.raises(ParameterError) as err:
        PlantParameters(**{name: value})
    msg = str(err.value)
    assert f"{name}={value!r}" in msg and "> 0" in msg


@pytest.mark.parametrize("name", NON_NEGATIVE)
def test_negative_damping_and_friction_are_named(name):
    kwargs = {name: -0.25}
    if name == "mu_cb":
        kwargs["mu_sb"] = 0.8
    with pytest.raises(ParameterError) as err:
        PlantParameters(**kwargs)
    assert f"{name}=-0.25" in str(err.value) and ">= 0" in str(err.value)


@pytest.mark.parametrize("name", NON_NEGATIVE)
def test_zero_damping_and_friction_are_allowed(name):
    p = PlantParameters(**{name: 0.0, **({"mu_cb": 0.0} if name == "mu_sb" else {})})
    assert getattr(p, name) == 0.0


def test_mu_cb_above_mu_sb_is_named_with_both_values():
    with pytest.raises(ParameterError) as err:
        PlantParameters(mu_sb=0.4, mu_cb=0.5)
    msg = str(err.value)
    assert "mu_cb=0.5" in msg and "mu_sb=0.4" in msg
    assert PlantParameters(mu_sb=0.5, mu_cb=0.5).T_sb == PlantParameters(mu_sb=0.5, mu_cb=0.5).T_cb


@pytest.mark.parametrize("name", PlantParameters.names())
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_nan_and_inf_are_named(name, value):
    with pytest.raises(ParameterError) as err:
        PlantParameters(**{name: value})
    assert f"{name}={value!r}" in str(err.value) and "finite" in str(err.value)


@pytest.mark.parametrize("value", ["2122", None, True, [1.0], {"v": 1}])
def test_wrong_types_are_named(value):
    with pytest.raises(ParameterError) as err:
        PlantParameters(J_r=value)
    msg = str(err.value)
    assert f"J_r={value!r}" in msg and "expected a number" in msg and "kg·m²" in msg


def test_unknown_name_is_named_and_known_names_listed():
    with pytest.raises(ParameterError) as err:
        PlantParameters.from_mapping({"J_r": 1.0, "Jr": 2.0})
    msg = str(err.value)
    assert "'Jr'" in msg and "J_r" in msg and "v_f" in msg
    p = PlantParameters.from_mapping({"J_r": 1000.0, "Jr": 2.0, "drive_mode": "torque"}, ignore_unknown=True)
    assert p.J_r == 1000.0


def test_from_mapping_and_replace_build_on_a_base_and_validate():
    base = PlantParameters(W_ob=50000.0)
    p = PlantParameters.from_mapping({"mu_sb": 0.6}, base=base)
    assert (p.W_ob, p.mu_sb, p.J_r) == (50000.0, 0.6, 2122.0)
    assert p.replace(k=700.0).k == 700.0 and p.k == 654.0
    with pytest.raises(ParameterError, match=r"k=-1\.0"):
        p.replace(k=-1.0)
    assert p.as_dict()["W_ob"] == 50000.0 and set(p.as_dict()) == set(PlantParameters.names())


def test_errors_are_one_line_user_errors():
    with pytest.raises(DrillstringError) as err:
        PlantParameters(c=-3.0)
    assert "\n" not in str(err.value)
    assert isinstance(err.value, ValueError)


# -- geometry (eqs. 4-6) --------------------------------------------------------

def test_geometry_derives_eq_5_and_6():
    g = StringGeometry(D_p=0.127, d_p=0.1086, L_p=1000.0, D_c=0.2, d_c=0.07, L_c=200.0,
                       rho=7850.0, G=79.3e9, c_l=0.5, J_tool=10.0)
    Ip = math.pi / 32 * (0.127**4 - 0.1086**4)
    Ic = math.pi / 32 * (0.2**4 - 0.07**4)
    assert g.k == pytest.approx(79.3e9 / 1000.0 * Ip, rel=1e-12)
    assert g.J_b == pytest.approx(10.0 + 7850.0 * (4 * 1000.0 / 3 * Ip + 200.0 * Ic), rel=1e-12)
    assert g.c == pytest.approx(0.5 * 1000.0 / 3, rel=1e-12)
    p = g.apply(PlantParameters())
    assert (p.J_b, p.k, p.c) == (g.J_b, g.k, g.c) and p.J_r == 2122.0


@pytest.mark.parametrize("bad, fragment", [
    ({"d_p": 0.2}, "d_p=0.2"),
    ({"d_c": 0.3}, "d_c=0.3"),
    ({"L_p": 0.0}, "L_p=0.0"),
    ({"rho": -1.0}, "rho=-1.0"),
    ({"G": math.nan}, "G=nan"),
    ({"D_c": "0.2"}, "D_c='0.2'"),
])
def test_bad_geometry_is_named(bad, fragment):
    kwargs = dict(D_p=0.127, d_p=0.1086, L_p=1000.0, D_c=0.2, d_c=0.07, L_c=200.0)
    kwargs.update(bad)
    with pytest.raises(ParameterError) as err:
        StringGeometry(**kwargs)
    assert fragment in str(err.value)
