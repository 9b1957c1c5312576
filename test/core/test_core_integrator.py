"""The event-located integrator and ``simulate``: phase bookkeeping, stick consistency, API and errors."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from drillstring_sim.core.errors import ParameterError
from drillstring_sim.core.integrator import REVERSAL, SLIP, STICK, IntegratorState, Stepper, advance, classify
from drillstring_sim.core.model import driving_torque, make_rhs
from drillstring_sim.core.parameters import PlantParameters
from drillstring_sim.core.simulation import COLUMNS, simulate

P = PlantParameters()


@pytest.fixture(scope="module")
def velocity_run():
    """Sustained stick-slip: prescribed turntable velocity 5 rad/s (paper §3.2)."""
    return simulate(P, 60.0, drive_mode="velocity", command=5.0, dt=0.01)


@pytest.fixture(scope="module")
def torque_run():
    """Constant 10 kN·m: transient stick-slip, then steady slip."""
    return simulate(P, 60.0, drive_mode="torque", command=10000.0, dt=0.01, max_step=0.005)


@pytest.mark.parametrize("run", ["velocity_run", "torque_run"])
def test_stick_states_are_consistent(run, request):
    r = request.getfixturevalue(run)
    stuck = r.stuck
    assert stuck.any() and (~stuck).any()
    # stuck ⇒ ω_b == 0 exactly, friction balances the driving torque below T_sb, no acceleration
    assert np.all(r.omega_b[stuck] == 0.0)
    assert np.all(np.abs(r.T_fb[stuck]) <= P.T_sb)
    assert np.array_equal(r.T_fb[stuck], r.T_eb[stuck])
    assert np.all(r.alpha_b[stuck] == 0.0)
    # slipping ⇒ friction on the Stribeck curve, opposing the motion
    slip = ~stuck & (r.omega_b != 0.0)
    assert np.all(np.sign(r.T_fb[slip]) == np.sign(r.omega_b[slip]))
    assert np.all(np.abs(r.T_fb[slip]) <= P.T_sb * (1 + 1e-12))
    assert np.all(np.abs(r.T_fb[slip]) >= P.T_cb * (1 - 1e-12))
    assert np.allclose(r.alpha_b[~stuck], (r.T_eb[~stuck] - r.T_fb[~stuck]) / P.J_b, rtol=1e-12, atol=1e-9)
    # the stick phase holds θ_b
    seg = np.flatnonzero(stuck[1:] & stuck[:-1])
    assert np.all(r.theta_b[seg + 1] == r.theta_b[seg])


def test_events_alternate_and_lie_inside_their_steps(velocity_run):
    r = velocity_run
    kinds = [k for _, k in r.events]
    times = np.array([t for t, _ in r.events])
    assert kinds[0] == SLIP and kinds[1] == STICK and REVERSAL not in kinds
    assert all(a != b for a, b in zip(kinds, kinds[1:]))  # slip, stick, slip, ...
    assert np.all(np.diff(times) > 0)
    # each event lies in the output step where the sampled phase flips
    flips = np.flatnonzero(r.stuck[1:] != r.stuck[:-1])
    assert flips.size == len(times)
    assert np.all((times > r.t[flips]) & (times <= r.t[flips + 1] + 1e-12))


def test_velocity_drive_holds_the_turntable_velocity(velocity_run):
    r = velocity_run
    assert np.all(r.omega_r[1:] == 5.0)
    assert np.allclose(r.theta_r, 5.0 * r.t, rtol=1e-12, atol=1e-9)
    # T_m is the torque that holds ω_r: (c + c_r)ω_r + k·twist − c·ω_b
    assert np.allclose(r.T_m, P.c * (r.omega_r - r.omega_b) + P.k * (r.theta_r - r.theta_b) + P.c_r * r.omega_r)


def test_constant_torque_run_starts_stuck_and_breaks_away_at_T_sb(torque_run):
    r = torque_run
    assert r.stuck[0] and np.all(r.T_m == 10000.0)
    t_slip = next(t for t, k in r.events if k == SLIP)
    i = int(np.searchsorted(r.t, t_slip))  # first sample after the breakaway
    assert abs(r.T_eb[i - 1]) < P.T_sb <= abs(r.T_eb[i]) + 50.0  # T_eb rises ~10 N·m per step


def test_reversal_when_the_torque_at_rest_exceeds_T_sb():
    p = PlantParameters(mu_sb=0.2, mu_cb=0.1)  # T_sb ≈ 3018 N·m
    # bit slipping forwards, string twisted strongly backwards: it stops and reverses
    state = classify(0.0, (0.0, 0.0, 10.0, 0.5), p, "torque")
    assert not state.stuck and state.direction == 1.0
    new, events = advance(state, 0.0, 0.5, p, "torque", 0.01)
    assert [k for _, k in events] == [REVERSAL]
    assert new.direction == -1.0 and new.x[3] < 0.0 and not new.stuck
    t_ev = events[0][0]
    assert 0.0 < t_ev < 0.5


def test_classify():
    s = classify(2.0, (0.0, 0.0, 0.0, 5e-7), P, "torque")
    assert s.stuck and s.x[3] == 0.0 and s.t == 2.0
    s = classify(0.0, (30.0, 0.0, 0.0, 0.0), P, "torque")  # k·30 = 19620 > T_sb
    assert not s.stuck and s.direction == 1.0
    s = classify(0.0, (-30.0, 0.0, 0.0, 0.0), P, "torque")
    assert not s.stuck and s.direction == -1.0
    s = classify(0.0, (0.0, 0.0, 0.0, -3.0), P, "torque")
    assert not s.stuck and s.direction == -1.0 and s.x[3] == -3.0
    s = classify(0.0, (0.0, 0.0, 0.0, 0.0), P, "velocity", 5.0)
    assert s.x[1] == 5.0 and s.stuck


def test_stepper_advance_and_step_agree():
    st = Stepper(P, "torque", 0.005)
    s0 = classify(0.0, (0.0, 0.0, 0.0, 0.0), P, "torque")
    a, b = s0, s0
    tup = (s0.t, s0.x, s0.stuck, s0.direction)
    for i in range(4000):
        u = 12000.0 if i < 3000 else 3000.0
        a, ev_a = advance(a, u, 0.01, P, "torque", 0.005)
        b, ev_b = st.advance(b, u, 0.01)
        *tup, ev_c = st.step(*tup, u, 0.01)
        assert ev_a == ev_b == ev_c
    assert isinstance(a, IntegratorState)
    assert a == b == IntegratorState(*tup)


def test_substeps_converge_to_the_same_trajectory():
    coarse = simulate(P, 30.0, drive_mode="velocity", command=5.0, dt=0.02, max_step=0.02)
    fine = simulate(P, 30.0, drive_mode="velocity", command=5.0, dt=0.02, max_step=0.0025)
    assert coarse.t.shape == fine.t.shape
    assert np.max(np.abs(coarse.omega_b - fine.omega_b)) < 1e-4
    assert np.max(np.abs(coarse.omega_b - fine.omega_b)) > 0.0  # the sub-step is really used


def test_make_rhs_is_the_first_order_form():
    f = make_rhs(P, "torque", 9000.0, False, 1.0)
    tr, wr, tb, wb = 3.0, 5.0, 1.0, 2.0
    d = f(tr, wr, tb, wb)
    twist = P.c * (wr - wb) + P.k * (tr - tb)
    T_fb = P.R_b * P.W_ob * (P.mu_cb + (P.mu_sb - P.mu_cb) * math.exp(-P.gamma * wb / P.v_f))
    assert d[0] == wr and d[2] == wb
    assert d[1] == pytest.approx((9000.0 - twist - P.c_r * wr) / P.J_r, rel=1e-14)
    assert d[3] == pytest.approx((twist - P.c_b * wb - T_fb) / P.J_b, rel=1e-14)
    stuck = make_rhs(P, "torque", 9000.0, True, 1.0)(tr, wr, tb, 0.0)
    assert stuck[2:] == (0.0, 0.0)
    assert make_rhs(P, "velocity", 5.0, False, 1.0)(tr, wr, tb, wb)[1] == 0.0


@pytest.mark.parametrize("dt", [0.0, -0.01, math.nan, math.inf])
def test_bad_step_is_named(dt):
    s = classify(0.0, (0.0, 0.0, 0.0, 0.0), P, "torque")
    with pytest.raises(ParameterError, match=r"dt=" + (r"nan" if dt != dt else re.escape(repr(dt)))):
        advance(s, 0.0, dt, P)


def test_bad_drive_mode_and_max_step_are_named():
    s = classify(0.0, (0.0, 0.0, 0.0, 0.0), P, "torque")
    with pytest.raises(ParameterError, match="drive_mode='speed'"):
        advance(s, 0.0, 0.01, P, "speed")
    with pytest.raises(ParameterError, match="max_step=0"):
        Stepper(P, "torque", 0)
    with pytest.raises(ParameterError, match="max_step=nan"):
        advance(s, 0.0, 0.01, P, "torque", math.nan)


# -- simulate() -------------------------------------------------------------------

def test_simulate_result_shape_and_columns(velocity_run):
    r = velocity_run
    assert r.t.size == 6001 and r.t[0] == 0.0 and r.t[-1] == pytest.approx(60.0)
    assert np.allclose(np.diff(r.t), 0.01)
    a = r.as_array()
    assert a.shape == (6001, len(COLUMNS))
    for j, name in enumerate(COLUMNS):
        assert np.array_equal(a[:, j], r.column(name).astype(float))
    assert r.stuck.dtype == bool and r.params is P
    assert np.array_equal(r.theta_br, r.theta_b - r.theta_r) and np.array_equal(r.omega_br, r.omega_b - r.omega_r)


def test_closed_loop_calls_the_controller_each_period_with_zoh():
    calls = []

    def controller(t, y):
        calls.append((t, y.t, y.omega_r))
        return 2000.0 if t < 1.0 else -500.0

    r = simulate(P, 2.0, controller=controller, dt=0.1)
    assert [c[0] for c in calls] == pytest.approx([i * 0.1 for i in range(20)])
    assert all(c[0] == c[1] for c in calls)
    assert np.all(r.T_m[1:11] == 2000.0) and np.all(r.T_m[11:] == -500.0)


@pytest.mark.parametrize("kwargs, fragment", [
    ({"duration_s": 0.0}, "duration_s=0.0"),
    ({"duration_s": math.nan}, "duration_s=nan"),
    ({"dt": -0.01}, "dt=-0.01"),
    ({"dt": True}, "dt=True"),
    ({"command": math.inf}, "command=inf"),
    ({"drive_mode": "position"}, "drive_mode='position'"),
])
def test_simulate_bad_arguments_are_named(kwargs, fragment):
    args = {"duration_s": 1.0, **kwargs}
    duration = args.pop("duration_s")
    with pytest.raises(ParameterError) as err:
        simulate(P, duration, **args)
    assert fragment in str(err.value)


def test_non_finite_controller_output_is_reported_with_its_time():
    with pytest.raises(FloatingPointError, match=r"controller returned nan at t=0\.500000 s"):
        simulate(P, 1.0, controller=lambda t, y: math.nan if t >= 0.5 else 0.0, dt=0.1)


def test_csv_header_columns_and_values(velocity_run, tmp_path):
    path = tmp_path / "run.csv"
    velocity_run.to_csv(path)
    lines = path.read_text().splitlines()
    assert lines[0] == "t,theta_r,omega_r,theta_b,omega_b,alpha_b,T_m,T_eb,T_fb,stuck"
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert data.shape == (6001, 10)
    assert np.allclose(data, velocity_run.as_array(), rtol=1e-9, atol=1e-6)
    assert set(np.unique(data[:, 9])) == {0.0, 1.0}
    assert driving_torque(*data[100, 1:5], P) == pytest.approx(data[100, 7], rel=1e-8)

