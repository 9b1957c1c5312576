"""The bit friction law of eqs. 3/16/18: both directions of rotation, the stick band, the frictionless case."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drillstring_sim.core.friction import friction_torque, is_stuck, slip_friction
from drillstring_sim.core.model import PlantOutputs, driving_torque, holding_torque, make_outputs, outputs
from drillstring_sim.core.parameters import PlantParameters

P = PlantParameters()
RW = P.R_b * P.W_ob


def stribeck(speed, p=P):
    """Eq. 3, slip branch, magnitude at |ω_b| = speed (written out independently)."""
    return p.R_b * p.W_ob * (p.mu_cb + (p.mu_sb - p.mu_cb) * math.exp(-p.gamma * speed / p.v_f))


@pytest.mark.parametrize("speed", [1e-3, 0.5, 2.0, 12.0, 60.0])
def test_slip_friction_opposes_motion_in_both_directions(speed):
    forward = friction_torque(speed, 0.0, P)
    backward = friction_torque(-speed, 0.0, P)
    assert forward == pytest.approx(stribeck(speed), rel=1e-14)
    assert backward == -forward  # odd in ω_b
    assert slip_friction(speed, 1.0, P) == pytest.approx(forward, rel=1e-14)
    assert slip_friction(-speed, -1.0, P) == pytest.approx(backward, rel=1e-14)
    # while slipping the driving torque does not matter
    assert friction_torque(speed, 1e6, P) == forward


def test_stribeck_curve_falls_from_static_to_coulomb_level():
    speeds = np.linspace(2e-6, 50.0, 2001)
    T = friction_torque(speeds, 0.0, P)
    assert np.all(np.diff(T) < 0)  # decreasing with speed (gamma > 0)
    assert T[0] == pytest.approx(P.T_sb, rel=1e-5)
    assert T[-1] == pytest.approx(P.T_cb, rel=1e-9)
    assert np.all((T <= P.T_sb) & (T >= P.T_cb))


@pytest.mark.parametrize("T_eb", [0.0, 5000.0, -5000.0, 12000.0, -12000.0])
@pytest.mark.parametrize("omega_b", [0.0, 5e-7, -5e-7])
def test_inside_the_band_below_T_sb_the_bit_sticks_and_friction_balances(omega_b, T_eb):
    assert abs(T_eb) < P.T_sb
    assert is_stuck(omega_b, T_eb, P)
    assert friction_torque(omega_b, T_eb, P) == T_eb


@pytest.mark.parametrize("T_eb", [12100.0, -12100.0, 3e4, -3e4])
def test_inside_the_band_above_T_sb_friction_is_the_static_limit_against_T_eb(T_eb):
    assert not is_stuck(0.0, T_eb, P)
    assert friction_torque(0.0, T_eb, P) == math.copysign(P.T_sb, T_eb)


def test_band_edge_is_D_v():
    inside, outside = 0.999 * P.D_v, 1.001 * P.D_v
    assert is_stuck(inside, 100.0, P) and is_stuck(-inside, 100.0, P)
    assert not is_stuck(outside, 100.0, P) and not is_stuck(-outside, 100.0, P)
    assert friction_torque(-outside, 100.0, P) == pytest.approx(-stribeck(outside), rel=1e-14)


def test_frictionless_case_eq_17():
    p = PlantParameters(W_ob=0.0)
    assert p.T_sb == 0.0 and p.T_cb == 0.0
    w = np.array([-10.0, -1e-7, 0.0, 1e-7, 10.0])
    assert np.all(friction_torque(w, 0.0, p) == 0.0)
    assert np.all(friction_torque(w, 5000.0, p) == 0.0)
    # nothing holds the bit: it never sticks, not even at rest with no torque
    assert not np.any(is_stuck(w, 0.0, p))


def test_equal_coefficients_eq_18_give_constant_coulomb_friction():
    p = PlantParameters(mu_sb=0.5, mu_cb=0.5)
    speeds = np.array([1e-3, 1.0, 10.0, 100.0])
    assert np.allclose(friction_torque(speeds, 0.0, p), p.T_cb, rtol=1e-15)
    assert np.allclose(friction_torque(-speeds, 0.0, p), -p.T_cb, rtol=1e-15)


def test_arrays_and_scalars_agree():
    w = np.array([-3.0, -1e-7, 0.0, 2e-7, 0.3, 7.0])
    T = np.array([100.0, -20000.0, 500.0, 13000.0, 0.0, -4.0])
    vector = friction_torque(w, T, P)
    scalar = [friction_torque(float(a), float(b), P) for a, b in zip(w, T)]
    assert np.array_equal(vector, np.array(scalar))
    assert np.ndim(friction_torque(1.0, 0.0, P)) == 0
    assert list(is_stuck(w, T, P)) == [bool(is_stuck(float(a), float(b), P)) for a, b in zip(w, T)]


# -- derived torques of the model (eqs. 13, 15) ---------------------------------

def test_driving_and_holding_torque():
    tr, wr, tb, wb = 3.0, 5.0, 1.0, 2.0
    assert driving_torque(tr, wr, tb, wb, P) == pytest.approx(P.c * 3.0 + P.k * 2.0 - P.c_b * 2.0, rel=1e-15)
    assert holding_torque(tr, wr, tb, wb, P) == pytest.approx(P.c * 3.0 + P.k * 2.0 + P.c_r * 5.0, rel=1e-15)


@pytest.mark.parametrize("drive_mode", ["torque", "velocity"])
@pytest.mark.parametrize("x, stuck, direction", [
    ((3.0, 5.0, 1.0, 2.0), False, 1.0),
    ((3.0, -5.0, 4.0, -2.0), False, -1.0),
    ((3.0, 5.0, 1.0, 0.0), True, 1.0),
])
def test_outputs_follow_the_friction_law(drive_mode, x, stuck, direction):
    u = 8000.0
    y = outputs(1.5, x, stuck, direction, u, P, drive_mode)
    assert isinstance(y, PlantOutputs)
    assert y == make_outputs(P, drive_mode)(1.5, x, stuck, direction, u)
    T_eb = driving_torque(*x, P)
    assert y.T_eb == pytest.approx(T_eb, rel=1e-15)
    if stuck:
        assert y.T_fb == y.T_eb and y.alpha_b == 0.0 and y.stuck
    else:
        assert y.T_fb == pytest.approx(friction_torque(x[3], T_eb, P), rel=1e-14)
        assert y.alpha_b == pytest.approx((y.T_eb - y.T_fb) / P.J_b, rel=1e-13)
    assert y.T_m == (u if drive_mode == "torque" else pytest.approx(holding_torque(*x, P), rel=1e-15))
    assert y.theta_br == x[2] - x[0] and y.omega_br == x[3] - x[1]
