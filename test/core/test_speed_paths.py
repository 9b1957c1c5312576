"""The fast paths of the offline loop compute exactly what the general code does.

* the fused RK4 step of the torque-driven slip phase equals the generic
  :func:`_rk4` on the phase's accelerations, bit for bit;
* the PID's path for the paper's plain form equals its general path, bit for bit;
* :func:`simulate` with a ``speeds_only`` controller equals the same controller
  called through the ``(t, y)`` protocol;
* the derived columns computed for all instants at once equal the per-instant
  :func:`make_outputs` (to numpy's ``exp``).
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from drillstring_pid.pid import PID, PIDGains
from drillstring_sim.core.integrator import _rk4, _slip_rk4_torque
from drillstring_sim.core.model import make_outputs, make_phase_accelerations, output_columns
from drillstring_sim.core.parameters import PlantParameters
from drillstring_sim.core.simulation import COLUMNS, simulate

P = PlantParameters()


@pytest.mark.parametrize("params", [P, PlantParameters(gamma=0.9, v_f=2.0, W_ob=50000.0)])
@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_fused_slip_rk4_is_the_generic_rk4(params, direction):
    fused = _slip_rk4_torque(params, direction)
    accelerations = make_phase_accelerations(params, "torque", False, direction)
    rng = random.Random(7)
    for _ in range(2000):
        x = (rng.uniform(-50, 50), rng.uniform(-20, 20), rng.uniform(-50, 50), direction * rng.uniform(0, 20))
        h, u = rng.choice([0.01, 0.005, rng.uniform(1e-9, 0.02)]), rng.uniform(-2e4, 2e4)
        assert fused(x, h, u) == _rk4(accelerations, x, h, u)


def _general(gains: PIDGains) -> PID:
    pid = PID(gains)
    pid._plain = False  # force the general path with the same gains
    return pid


@pytest.mark.parametrize("gains", [PIDGains(), PIDGains(K_p=3.0, K_i=0.7, K_d=0.0, setpoint_rad_s=-4.0)])
def test_pid_plain_path_is_the_general_path(gains):
    fast, general = PID(gains), _general(gains)
    assert fast._plain and not general._plain
    rng = random.Random(3)
    t = 0.0
    for i in range(3000):
        t += rng.choice([0.01, 0.0, 0.013, -0.002]) if i else 0.0  # also repeated and backwards stamps
        w_r, w_b = rng.uniform(-20, 20), rng.uniform(-20, 20)
        if i == 1500:
            fast.skip_gap(), general.skip_gap()
        assert fast.update(t, w_r, w_b) == general.update(t, w_r, w_b)
        assert (fast.integral_nm, fast._e_i_prev, fast._sat_prev, fast.saturated, fast.output_nm) == (
            general.integral_nm, general._e_i_prev, general._sat_prev, general.saturated, general.output_nm)


def test_pid_switching_out_of_the_plain_form_mid_run():
    """Limits set at run time apply from the next sample, as on the general path throughout."""
    fast, general = PID(), _general(PIDGains())
    limited = PIDGains(u_max_nm=200.0, anti_windup="back_calculation", tracking_time_s=0.5)
    saturated = []
    for i in range(400):
        if i == 200:
            fast.set_gains(limited)
            general.set_gains(limited)
        w = 0.02 * i
        assert fast.update(0.01 * i, w, 0.9 * w) == general.update(0.01 * i, w, 0.9 * w)
        assert fast.integral_nm == general.integral_nm
        saturated.append(fast.saturated)
    assert not fast._plain and not any(saturated[:200]) and any(saturated[200:])
    fast.gains = PIDGains()
    assert fast._plain


def test_simulate_speeds_only_controller_equals_the_y_protocol():
    gains = PIDGains()
    direct = simulate(P, 60.0, controller=PID(gains), dt=0.01)
    via_y = simulate(P, 60.0, controller=lambda t, y, pid=PID(gains): pid(t, y), dt=0.01)
    assert direct.events and direct.events == via_y.events
    np.testing.assert_array_equal(direct.as_array(), via_y.as_array())


@pytest.mark.parametrize("drive_mode,command", [("torque", 10000.0), ("velocity", 5.0)])
def test_output_columns_equal_make_outputs(drive_mode, command):
    r = simulate(P, 30.0, drive_mode=drive_mode, command=command, dt=0.01)
    assert r.stuck.any() and not r.stuck.all()
    out = make_outputs(P, drive_mode)
    x = np.column_stack([r.theta_r, r.omega_r, r.theta_b, r.omega_b])
    direction = np.where(r.omega_b < 0.0, -1.0, 1.0)
    rows = np.array([out(t, tuple(xi), bool(s), d, command) for t, xi, s, d in zip(r.t, x, r.stuck, direction)])
    cols = output_columns(P, drive_mode, x, r.stuck, direction, command)
    for name in ("alpha_b", "T_m", "T_eb", "T_fb"):
        j = COLUMNS.index(name)
        scale = max(np.max(np.abs(rows[:, j])), 1.0)
        assert np.max(np.abs(cols[name] - rows[:, j])) <= 1e-14 * scale, name
        assert np.max(np.abs(getattr(r, name) - rows[:, j])) <= 1e-14 * scale, name
    assert math.isfinite(float(np.sum(cols["T_fb"])))
