"""The paper's PID (eq. 21): numbers in the paper's form, limits, both anti-windup modes, filter, reset."""

from __future__ import annotations

import math

import pytest

from drillstring_pid.pid import PID, PIDGains
from drillstring_sim.core.errors import ParameterError
from drillstring_sim.core.model import PlantOutputs


def test_defaults_are_eq_22():
    g = PIDGains()
    assert (g.K_p, g.K_i, g.K_d, g.setpoint_rad_s) == (15.0, 35.0, 12.0, 12.0)
    assert g.u_min_nm == -math.inf and g.u_max_nm == math.inf
    assert g.anti_windup == "none" and g.derivative_filter_s == 0.0


def test_paper_form_numbers():
    """U = K_p(Ω − ω_b) + K_i∫(Ω − ω_r)dτ + K_d(ω_r − ω_b), integral by the left rectangle rule."""
    pid = PID()
    assert pid.update(0.0, omega_r=0.0, omega_b=0.0) == 15.0 * 12.0
    # the error of the first sample (Ω − ω_r = 12) is held for 0.01 s
    u = pid.update(0.01, omega_r=2.0, omega_b=1.0)
    assert u == pytest.approx(15.0 * (12.0 - 1.0) + 35.0 * 12.0 * 0.01 + 12.0 * (2.0 - 1.0), rel=1e-15)
    assert pid.integral_nm == pytest.approx(4.2, rel=1e-15)
    u = pid.update(0.03, omega_r=4.0, omega_b=5.0)
    assert pid.integral_nm == pytest.approx(4.2 + 35.0 * (12.0 - 2.0) * 0.02, rel=1e-14)
    assert u == pytest.approx(15.0 * 7.0 + pid.integral_nm + 12.0 * (4.0 - 5.0), rel=1e-14)
    assert pid.output_nm == u and not pid.saturated


def test_each_term_acts_on_its_own_signal():
    # P on the bit speed only
    assert PID(K_p=2.0, K_i=0.0, K_d=0.0).update(0.0, omega_r=100.0, omega_b=3.0) == 2.0 * 9.0
    # D on the twist rate ω_r − ω_b only
    assert PID(K_p=0.0, K_i=0.0, K_d=4.0).update(0.0, omega_r=7.0, omega_b=2.0) == 4.0 * 5.0
    # I on the turntable speed only
    pid = PID(K_p=0.0, K_i=3.0, K_d=0.0)
    for i in range(101):
        u = pid.update(i * 0.1, omega_r=10.0, omega_b=-50.0)
    assert u == pytest.approx(3.0 * 2.0 * 10.0, rel=1e-12)  # 10 s of error 2 rad/s


def test_controller_protocol_reads_plant_outputs():
    y = PlantOutputs(0.0, 0.0, 2.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, False)
    assert PID()(0.0, y) == PID().update(0.0, 2.0, 1.0)


def test_repeated_time_stamp_does_not_integrate():
    pid = PID()
    pid.update(1.0, 0.0, 0.0)
    pid.update(1.0, 0.0, 0.0)
    assert pid.integral_nm == 0.0
    pid.update(0.5, 0.0, 0.0)  # going back in time neither
    assert pid.integral_nm == 0.0


def test_output_limits_clamp_and_flag_saturation():
    pid = PID(u_min_nm=-100.0, u_max_nm=150.0)
    assert pid.update(0.0, 0.0, 0.0) == 150.0 and pid.saturated
    assert pid.update(0.1, 0.0, 30.0) == -100.0 and pid.saturated  # 15·(−18) + ... < −100
    assert PID(u_min_nm=-100.0, u_max_nm=1000.0).update(0.0, 0.0, 0.0) == 180.0


def _wind_up(mode, steps=200, dt=0.01, **extra):
    """Saturated high for ``steps`` samples with a constant positive error."""
    pid = PID(K_p=0.0, K_i=10.0, K_d=0.0, u_max_nm=5.0, anti_windup=mode, **extra)
    for i in range(steps):
        pid.update(i * dt, omega_r=0.0, omega_b=0.0)  # e_i = 12 rad/s
    return pid


def test_without_anti_windup_the_integral_winds_up():
    pid = _wind_up("none")
    assert pid.integral_nm == pytest.approx(10.0 * 12.0 * 1.99, rel=1e-12)
    assert pid.output_nm == 5.0


def test_conditional_integration_stops_while_saturated_and_pushing():
    pid = _wind_up("conditional")
    # integrates until the output saturates (one sample of 1.2 N·m at a time), then stops
    assert 5.0 <= pid.integral_nm <= 5.0 + 1.2 + 1e-12
    frozen = pid.integral_nm
    pid.update(2.0, omega_r=0.0, omega_b=0.0)
    assert pid.integral_nm == frozen
    # an error that drives the output back out of saturation is integrated
    pid.update(2.01, omega_r=30.0, omega_b=0.0)  # e_i = −18 (integrated from the next sample)
    pid.update(2.02, omega_r=30.0, omega_b=0.0)
    assert pid.integral_nm == pytest.approx(frozen - 10.0 * 18.0 * 0.01, rel=1e-12)


def test_back_calculation_bleeds_the_integral_towards_the_limit():
    T_t = 0.5
    pid = _wind_up("back_calculation", steps=2000, tracking_time_s=T_t)
    # equilibrium of dI/dt = K_i·e + (u_sat − u)/T_t with u = I: I = u_max + K_i·e·T_t
    assert pid.integral_nm == pytest.approx(5.0 + 10.0 * 12.0 * T_t, rel=1e-6)
    # one step by hand
    pid = PID(K_p=0.0, K_i=10.0, K_d=0.0, u_max_nm=5.0, anti_windup="back_calculation", tracking_time_s=T_t)
    pid.update(0.0, 0.0, 0.0)           # I = 0, u = 0: not saturated
    pid.update(1.0, 0.0, 0.0)           # I = 120, u = 120 -> 5
    before = pid.integral_nm
    pid.update(1.1, 0.0, 0.0)
    assert pid.integral_nm == pytest.approx(before + (10.0 * 12.0 + (5.0 - 120.0) / T_t) * 0.1, rel=1e-12)


def test_derivative_filter_is_a_first_order_low_pass():
    tau, dt = 0.2, 0.01
    pid = PID(K_p=0.0, K_i=0.0, K_d=1.0, derivative_filter_s=tau)
    assert pid.update(0.0, 0.0, 0.0) == 0.0
    out = [pid.update(i * dt, omega_r=1.0, omega_b=0.0) for i in range(1, 400)]
    a = dt / (tau + dt)
    assert out[0] == pytest.approx(a, rel=1e-12)
    assert out[1] == pytest.approx(a + (1 - a) * a, rel=1e-12)
    assert out[-1] == pytest.approx(1.0, abs=1e-6)
    i63 = next(i for i, v in enumerate(out) if v >= 1 - math.exp(-1))
    assert abs((i63 + 1) * dt - tau) <= 2 * dt  # time constant ≈ tau
    # unfiltered: the step passes at once
    assert PID(K_p=0.0, K_i=0.0, K_d=1.0).update(0.0, 1.0, 0.0) == 1.0


def test_reset_restarts_from_scratch():
    fresh = PID(derivative_filter_s=0.1, u_max_nm=1e4, anti_windup="conditional")
    used = PID(derivative_filter_s=0.1, u_max_nm=1e4, anti_windup="conditional")
    for i in range(50):
        used.update(i * 0.01, omega_r=i * 0.1, omega_b=i * 0.05)
    assert used.integral_nm != 0.0
    used.reset()
    assert used.integral_nm == 0.0 and not used.saturated and used.output_nm == 0.0
    seq = [(i * 0.01, 3.0 + i, 1.0) for i in range(10)]
    assert [used.update(*s) for s in seq] == [fresh.update(*s) for s in seq]


def test_set_gains_is_bumpless_and_skip_gap_skips_the_gap():
    pid = PID()
    pid.update(0.0, 0.0, 0.0)
    pid.update(1.0, 0.0, 0.0)
    kept = pid.integral_nm
    pid.set_gains(PIDGains(K_i=70.0))
    assert pid.integral_nm == kept
    pid.skip_gap()
    pid.update(50.0, 0.0, 0.0)  # the 49 s gap is not integrated
    assert pid.integral_nm == kept
    pid.update(50.5, 0.0, 0.0)
    assert pid.integral_nm == pytest.approx(kept + 70.0 * 12.0 * 0.5, rel=1e-12)


@pytest.mark.parametrize("values, fragment", [
    ({"K_p": -1.0}, "K_p=-1.0"),
    ({"K_i": math.nan}, "K_i=nan"),
    ({"K_d": math.inf}, "K_d=inf"),
    ({"setpoint_rad_s": "12"}, "setpoint_rad_s='12'"),
    ({"K_p": True}, "K_p=True"),
    ({"u_min_nm": 10.0, "u_max_nm": 10.0}, "u_min_nm=10.0"),
    ({"anti_windup": "clamp"}, "anti_windup='clamp'"),
    ({"tracking_time_s": 0.0}, "tracking_time_s=0.0"),
    ({"derivative_filter_s": -0.1}, "derivative_filter_s=-0.1"),
    ({"Kp": 1.0}, "'Kp'"),
])
def test_bad_gains_are_named(values, fragment):
    with pytest.raises(ParameterError) as err:
        PIDGains.from_mapping(values)
    assert fragment in str(err.value)


def test_infinite_limits_are_allowed_and_ints_accepted():
    g = PIDGains.from_mapping({"K_p": 10, "u_max_nm": math.inf, "u_min_nm": -5000})
    assert g.K_p == 10.0 and isinstance(g.K_p, float) and g.u_min_nm == -5000.0
