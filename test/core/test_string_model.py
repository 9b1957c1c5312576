"""The discretised string (``drillstring_sim/core/string_model.py``): parameters, elements, matrices.

Pure numpy, no ROS.  Checks the validation messages (each names the
parameter and its value), the allocation of elements to sections, that the
elements add up to the sections' inertia and compliance, that N = 1 has the
form of eq. 1, and the stepper API on a small string.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from drillstring_sim.core.errors import ParameterError
from drillstring_sim.core.parameters import PlantParameters
from drillstring_sim.core.string_integrator import StringStepper, simulate_string
from drillstring_sim.core.string_model import (StringParameters, allocate_elements, discretize, natural_frequencies_hz,
                                               polar_moment_m4, string_from_plant, string_matrices)


@pytest.mark.parametrize("changes, message", [
    ({"pipe_id_m": 0.2}, "parameter pipe_id_m=0.2: must be below pipe_od_m=0.127"),
    ({"bha_id_m": 0.1651}, "parameter bha_id_m=0.1651: must be below bha_od_m=0.1651"),
    ({"n_elements": 0}, "parameter n_elements=0: must be >= 1"),
    ({"n_elements": 2.5}, "parameter n_elements=2.5: expected an integer"),
    ({"n_elements": True}, "parameter n_elements=True: expected an integer"),
    ({"pipe_length_m": -3.0}, "parameter pipe_length_m=-3.0: must be > 0"),
    ({"G_pa": float("nan")}, "parameter G_pa=nan: must be finite"),
    ({"rho_kg_m3": "steel"}, "parameter rho_kg_m3='steel': expected a number"),
    ({"J_td": 0.0}, "parameter J_td=0.0: must be > 0"),
    ({"pipe_damping_nm_s_rad_m": -1.0}, "parameter pipe_damping_nm_s_rad_m=-1.0: must be >= 0"),
    ({"W_ob": -1.0}, "parameter W_ob=-1.0: must be >= 0"),
    ({"pipe_od": 0.1}, "unknown string parameter 'pipe_od'"),
])
def test_each_bad_value_is_named_with_its_value(changes, message):
    with pytest.raises(ParameterError) as err:
        StringParameters().replace(**changes)
    print(err.value)
    assert str(err.value).startswith(message)


def test_integral_floats_are_element_counts_and_plant_names_go_to_the_bit():
    p = StringParameters.from_mapping({"n_elements": 40.0, "W_ob": 50000.0, "J_td": 900.0})
    assert p.n_elements == 40 and isinstance(p.n_elements, int)
    assert p.plant.W_ob == 50000.0 and p.J_td == 900.0 and p.plant.J_r == PlantParameters().J_r


@pytest.mark.parametrize("lengths, n, want", [([3000, 200], 200, [187, 13]), ([3000, 200], 2, [1, 1]),
                                              ([3000, 200], 3, [2, 1]), ([100, 100], 7, [4, 3]),
                                              ([3000, 1], 10, [9, 1]), ([3000], 5, [5]), ([3000, 200], 1, [1])])
def test_elements_follow_the_lengths_with_at_least_one_per_section(lengths, n, want):
    assert allocate_elements(lengths, n) == want


@pytest.mark.parametrize("n", [1, 2, 7, 200])
def test_elements_add_up_to_the_sections(n):
    p = StringParameters(n_elements=n, J_bit_kg_m2=12.0, top_damping_nm_s_rad=300.0, bit_damping_nm_s_rad=40.0,
                         pipe_damping_nm_s_rad_m=0.02, bha_damping_nm_s_rad_m=0.05, kelvin_voigt_s=0.003)
    m = discretize(p)
    pipe, bha = polar_moment_m4(p.pipe_od_m, p.pipe_id_m), polar_moment_m4(p.bha_od_m, p.bha_id_m)
    inertia = p.rho_kg_m3 * (pipe * p.pipe_length_m + bha * p.bha_length_m)
    compliance = p.pipe_length_m / (p.G_pa * pipe) + p.bha_length_m / (p.G_pa * bha)
    fluid = 0.02 * p.pipe_length_m + 0.05 * p.bha_length_m
    assert m.n_elements == n and m.n_nodes == n + 1
    assert m.J.sum() == pytest.approx(inertia + p.J_td + 12.0, rel=1e-12)
    assert (1.0 / m.k).sum() == pytest.approx(compliance, rel=1e-12)  # springs in series
    assert m.d.sum() == pytest.approx(fluid + 300.0 + 40.0, rel=1e-12)
    assert np.allclose(m.c, 0.003 * m.k, rtol=1e-15)
    assert m.z_m[-1] == pytest.approx(p.pipe_length_m + p.bha_length_m, rel=1e-12)
    M, C, K = string_matrices(m)
    assert np.allclose(K.sum(axis=1), 0.0, atol=1e-9 * m.k.max())  # a rigid rotation twists nothing
    assert np.allclose(C.sum(axis=1), m.d, rtol=1e-12)  # ... and is damped by the fluid only
    assert np.allclose(K, K.T) and np.allclose(C, C.T) and np.allclose(M, np.diag(m.J))


def test_one_element_has_the_form_of_eq_1():
    p = PlantParameters()
    m = string_from_plant(p)
    M, C, K = string_matrices(m)
    assert np.array_equal(M, np.diag([p.J_r, p.J_b]))
    assert np.array_equal(K, [[p.k, -p.k], [-p.k, p.k]])
    assert np.array_equal(C, [[p.c + p.c_r, -p.c], [-p.c, p.c + p.c_b]])
    # the geometry with N = 1: one element over pipe and BHA, half its inertia at each end
    g = discretize(StringParameters(n_elements=1))
    assert g.n_elements == 1 and g.J[0] > StringParameters().J_td and g.J[1] > 0


def test_frequencies_free_top_include_the_rigid_mode():
    m = discretize(StringParameters(n_elements=30))
    free, fixed = natural_frequencies_hz(m, "free", None), natural_frequencies_hz(m, "fixed", None)
    assert len(free) == 31 and len(fixed) == 30
    assert abs(free[0]) < 1e-6 and np.all(np.diff(fixed) > 0)
    assert np.all(free[1:] >= fixed - 1e-9)  # freeing a node lowers no frequency (interlacing)


def test_the_stepper_advances_a_state_like_simulate():
    """One control period at a time through ``advance`` equals ``simulate_string`` (both methods)."""
    m = discretize(StringParameters(n_elements=6))
    for method in ("exponential", "rk4"):
        stepper = StringStepper(m, "velocity", 0.002, method)
        state = stepper.initial_state(u=5.0)
        events = []
        for _ in range(1500):
            state, ev = stepper.advance(state, 5.0, 0.01)
            events += ev
        r = simulate_string(m, 15.0, drive_mode="velocity", command=5.0, max_step=0.002, method=method)
        assert len(events) == len(r.events) >= 2
        assert np.allclose(state.theta, r.theta[-1], rtol=0, atol=1e-9)
        assert np.allclose(state.omega, r.omega[-1], rtol=0, atol=1e-9)
        y = stepper.outputs(state, 5.0)
        assert y.omega_r == 5.0 and y.theta_b == pytest.approx(r.theta_b[-1], abs=1e-9)
        assert y.T_m == pytest.approx(r.T_m[-1], rel=1e-9)


def test_the_stepper_rejects_bad_arguments():
    m = discretize(StringParameters(n_elements=3))
    for kwargs, text in (({"drive_mode": "speed"}, "drive_mode='speed'"), ({"method": "euler"}, "method='euler'"),
                         ({"max_step": 0.0}, "max_step=0.0")):
        with pytest.raises(ParameterError, match=text):
            StringStepper(m, **kwargs)
    with pytest.raises(ParameterError, match="theta and omega need 4 entries"):
        StringStepper(m).initial_state(theta=np.zeros(3))
    assert math.isinf(StringStepper(m, method="rk4").slip_step_limit)
