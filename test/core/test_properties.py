"""Property-based tests of the friction law and the integrator over random valid parameters.

For every drawn parameter set and drive: outputs stay finite, stick states
are consistent (a stuck bit has zero velocity and |T_fb| ≤ T_sb; a slipping
bit's friction opposes its motion and lies between T_cb and T_sb), and the
energy balance closes: the motor's work equals the energy dissipated by the
dampers and the bit friction plus the change of kinetic and spring energy.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drillstring_sim.core.friction import friction_torque
from drillstring_sim.core.parameters import PlantParameters
from drillstring_sim.core.simulation import simulate


def _scaled(name, lo, hi):
    base = getattr(PlantParameters(), name)
    return st.floats(lo * base, hi * base, allow_nan=False)


@st.composite
def parameter_sets(draw):
    mu_sb = draw(st.floats(0.2, 1.0))
    mu_cb = draw(st.floats(0.05, 1.0).filter(lambda m: m <= mu_sb))
    return PlantParameters(
        J_r=draw(_scaled("J_r", 0.3, 3.0)), J_b=draw(_scaled("J_b", 0.3, 3.0)),
        k=draw(_scaled("k", 0.3, 3.0)), c=draw(_scaled("c", 0.0, 3.0)),
        c_r=draw(_scaled("c_r", 0.0, 3.0)), c_b=draw(_scaled("c_b", 0.0, 3.0)),
        W_ob=draw(_scaled("W_ob", 0.0, 1.5)), mu_sb=mu_sb, mu_cb=mu_cb,
        gamma=draw(st.floats(0.0, 3.0)), v_f=draw(st.floats(0.2, 5.0)),
    )


drives = st.one_of(
    st.tuples(st.just("torque"), st.floats(-20000.0, 20000.0)),
    st.tuples(st.just("velocity"), st.floats(-15.0, 15.0)),
)

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(p=parameter_sets(), omega=st.floats(-20, 20), T_eb=st.floats(-30000, 30000))
def test_friction_law_bounds_and_direction(p, omega, T_eb):
    T_fb = float(friction_torque(omega, T_eb, p))
    assert math.isfinite(T_fb)
    assert abs(T_fb) <= p.T_sb * (1 + 1e-12) + 1e-9
    if abs(omega) >= p.D_v and p.R_b * p.W_ob > 0:
        assert math.copysign(1.0, T_fb) == math.copysign(1.0, omega)  # opposes the motion
        assert abs(T_fb) >= p.T_cb * (1 - 1e-12)
    elif abs(T_eb) < p.T_sb:
        assert T_fb == T_eb  # stuck: friction balances the driving torque
    # mirror symmetry: reversing velocity and torque reverses the friction
    assert float(friction_torque(-omega, -T_eb, p)) == -T_fb


def energy_residual(r, p, drive_mode):
    """(input work, |work − dissipated − Δstored|) by trapezoidal quadrature of the samples."""
    t = r.t
    twist = r.theta_r - r.theta_b
    stored = 0.5 * p.J_r * r.omega_r**2 + 0.5 * p.J_b * r.omega_b**2 + 0.5 * p.k * twist**2
    if drive_mode == "velocity":
        # the prescribed-velocity drive holds ω_r: count turntable inertia as external
        stored = stored - 0.5 * p.J_r * r.omega_r**2
    power_in = r.T_m * r.omega_r
    power_loss = (p.c * (r.omega_r - r.omega_b) ** 2 + p.c_r * r.omega_r**2 + p.c_b * r.omega_b**2
                  + r.T_fb * r.omega_b)
    work = np.trapezoid(power_in, t)
    lost = np.trapezoid(power_loss, t)
    return work, abs(work - lost - (stored[-1] - stored[0]))


@SETTINGS
@given(p=parameter_sets(), drive=drives)
def test_integrator_finite_consistent_and_energy_closes(p, drive):
    drive_mode, command = drive
    r = simulate(p, 20.0, drive_mode=drive_mode, command=command, dt=0.002)
    data = r.as_array()
    assert np.all(np.isfinite(data))
    stuck = r.stuck
    assert np.all(r.omega_b[stuck] == 0.0)
    assert np.all(np.abs(r.T_fb[stuck]) <= p.T_sb * (1 + 1e-9) + 1e-9)
    slipping = ~stuck & (np.abs(r.omega_b) > 1e-9) & (p.R_b * p.W_ob * p.mu_cb > 0)
    assert np.all(np.sign(r.T_fb[slipping]) == np.sign(r.omega_b[slipping]))
    # every event changes phase: breakaway and stick alternate with the stuck flag
    kinds = [kind for _, kind in r.events]
    assert all(a != b for a, b in zip(kinds, kinds[1:]) if {a, b} <= {"stick", "slip"})
    work, residual = energy_residual(r, p, drive_mode)
    scale = max(abs(work), np.max(np.abs(r.T_m * r.omega_r)) * r.t[-1] * 1e-3, 1.0)
    assert residual <= 2e-3 * scale, (residual, work)


def test_energy_balance_detects_a_wrong_friction_sign():
    """The energy check is sharp: flipping the friction's work breaks it."""
    p = PlantParameters()
    r = simulate(p, 40.0, drive_mode="velocity", command=5.0, dt=0.002)
    work, residual = energy_residual(r, p, "velocity")
    assert residual <= 2e-3 * abs(work)
    r.T_fb = -r.T_fb
    _, broken = energy_residual(r, p, "velocity")
    assert broken > 0.1 * abs(work)
