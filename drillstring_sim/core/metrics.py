"""Stick-slip metrics as pure functions of sampled time series (numpy arrays).

Conventions (also in ``docs/model.md``):

* A *stick* sample is one where the bit is in the stick phase (``stuck``).
  The initial wind-up (stuck from t = 0 until the first breakaway) is a stick
  segment like any other but is excluded from the stick-time fraction and
  the stick-slip period, which describe the vibration, not the start-up.
* **SSI** (stick-slip severity index) = (ω_b,max − ω_b,min) / (2·ω_b,mean)
  over a window.  *Windowed*: over consecutive non-overlapping windows of
  ``window_s`` seconds, starting at the first breakaway; *cumulative*: over
  [first breakaway, t] for every t.  0 means a constant bit speed; 1 means
  the bit speed swings between 0 and twice its mean (full stick-slip).
* **Period**: mean time between consecutive breakaways (slip onsets), over
  the last ``last_n`` cycles.
* **Settling time**: the earliest t after which |y − target| ≤ band holds for
  the rest of the run (``None`` if it never settles).
* **Limit-cycle amplitude**: half the peak-to-peak of θ_br and ω_br in the
  relative phase plane over the tail of the run.
"""

from __future__ import annotations

import math

import numpy as np


def stick_segments(t, stuck) -> list[tuple[float, float]]:
    """Intervals ``(start, end)`` [s] during which the bit is stuck.

    An interval still open at the end of the run ends at ``t[-1]``.
    """
    t = np.asarray(t, dtype=float)
    s = np.asarray(stuck, dtype=bool)
    if s.size == 0:
        return []
    edges = np.diff(s.astype(np.int8))
    starts = list(np.flatnonzero(edges == 1) + 1)
    ends = list(np.flatnonzero(edges == -1) + 1)
    if s[0]:
        starts.insert(0, 0)
    if s[-1]:
        ends.append(len(s) - 1)
    return [(float(t[a]), float(t[b])) for a, b in zip(starts, ends)]


def breakaway_times(t, stuck) -> np.ndarray:
    """Times [s] of the samples at which a stuck bit starts to slip."""
    s = np.asarray(stuck, dtype=bool)
    idx = np.flatnonzero(s[:-1] & ~s[1:]) + 1
    return np.asarray(t, dtype=float)[idx]


def first_breakaway_time(t, stuck) -> float | None:
    """Time [s] the bit first breaks free (``None`` if it never moves or never stuck)."""
    times = breakaway_times(t, stuck)
    return float(times[0]) if times.size else None


def stick_slip_period(t, stuck, last_n: int = 5) -> float | None:
    """Mean breakaway-to-breakaway time [s] over the last ``last_n`` cycles."""
    times = breakaway_times(t, stuck)
    if times.size < 2:
        return None
    return float(np.mean(np.diff(times)[-last_n:]))


def stick_slip_frequency(t, stuck, last_n: int = 5) -> float | None:
    """1 / :func:`stick_slip_period` [Hz]."""
    period = stick_slip_period(t, stuck, last_n)
    return None if period is None else 1.0 / period


def stick_time_fraction(t, stuck) -> float:
    """Fraction of the time after the first breakaway that the bit is stuck (0 if it never moves)."""
    t = np.asarray(t, dtype=float)
    s = np.asarray(stuck, dtype=bool)
    t0 = first_breakaway_time(t, s)
    if t0 is None:
        return 0.0 if not s.any() else 1.0
    m = t >= t0
    dt = np.diff(t[m])
    if dt.size == 0:
        return 0.0
    return float(np.sum(dt * s[m][:-1]) / np.sum(dt))


def _ssi(w: np.ndarray) -> float:
    mean = float(np.mean(w))
    if mean <= 0.0:
        return math.inf if np.ptp(w) > 0 else 0.0
    return float((np.max(w) - np.min(w)) / (2.0 * mean))


def ssi(omega_b) -> float:
    """SSI = (ω_max − ω_min)/(2·ω_mean) of one window of bit speeds."""
    return _ssi(np.asarray(omega_b, dtype=float))


def ssi_windowed(t, omega_b, window_s: float = 10.0, t_start: float | None = None):
    """SSI over consecutive windows: returns ``(window_start_times, ssi_values)``."""
    t = np.asarray(t, dtype=float)
    w = np.asarray(omega_b, dtype=float)
    if window_s <= 0:
        raise ValueError(f"window_s={window_s!r}: must be > 0")
    t0 = t[0] if t_start is None else t_start
    starts, values = [], []
    edge = t0
    while edge + window_s <= t[-1] + 1e-9:
        # samples with edge <= t < edge + window_s (t is increasing)
        lo, hi = np.searchsorted(t, (edge, edge + window_s), side="left")
        if hi > lo:
            starts.append(edge)
            values.append(_ssi(w[lo:hi]))
        edge += window_s
    return np.asarray(starts), np.asarray(values)


def ssi_cumulative(t, omega_b, t_start: float | None = None):
    """SSI over [t_start, t] for every sample t ≥ t_start: ``(t, ssi)``."""
    t = np.asarray(t, dtype=float)
    w = np.asarray(omega_b, dtype=float)
    m = t >= (t[0] if t_start is None else t_start)
    tw, ww = t[m], w[m]
    if ww.size == 0:
        return tw, ww
    hi = np.maximum.accumulate(ww)
    lo = np.minimum.accumulate(ww)
    mean = np.cumsum(ww) / np.arange(1, ww.size + 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(mean > 0, (hi - lo) / (2.0 * mean), np.where(hi > lo, np.inf, 0.0))
    return tw, out


def settling_time(t, y, target: float, band: float) -> float | None:
    """Earliest time [s] after which |y − target| ≤ band until the end (``None``: never)."""
    t = np.asarray(t, dtype=float)
    outside = np.abs(np.asarray(y, dtype=float) - target) > band
    if not outside.any():
        return float(t[0])
    last = int(np.flatnonzero(outside)[-1])
    if last == len(t) - 1:
        return None
    return float(t[last + 1])


def limit_cycle_amplitude(t, theta_br, omega_br, tail_s: float = 30.0) -> tuple[float, float]:
    """Half peak-to-peak of (θ_br [rad], ω_br [rad/s]) over the last ``tail_s`` seconds."""
    t = np.asarray(t, dtype=float)
    m = t >= t[-1] - tail_s
    return (float(np.ptp(np.asarray(theta_br)[m]) / 2.0), float(np.ptp(np.asarray(omega_br)[m]) / 2.0))


def motor_torque_metrics(T_m, theta_r, drive_mode: str) -> dict[str, float]:
    """Peak and RMS motor torque [N·m] and the energy the motor delivered [J] over a run's samples.

    Torque drive: ``T_m`` of sample i is the command held over (i-1, i]; velocity drive: the holding
    torque varies within a period, so the energy is the trapezoidal rule over ``theta_r``.
    """
    T_m = np.asarray(T_m, dtype=float)
    d_theta = np.diff(np.asarray(theta_r, dtype=float))
    held = T_m[1:] if drive_mode == "torque" else 0.5 * (T_m[1:] + T_m[:-1])
    return {"peak_torque_nm": float(np.max(np.abs(T_m))), "rms_torque_nm": float(np.sqrt(np.mean(T_m ** 2))),
            "energy_j": float(np.sum(held * d_theta))}


def summarize(t, omega_r, omega_b, theta_br, omega_br, stuck, *, setpoint_rad_s: float | None = None,
              band_rad_s: float = 0.3, window_s: float = 10.0, tail_s: float = 30.0) -> dict[str, float | None]:
    """The headline metrics of one run, as a flat dict (SI units in the keys)."""
    t = np.asarray(t, dtype=float)
    tb = first_breakaway_time(t, stuck)
    out: dict[str, float | None] = {
        "first_breakaway_s": tb,
        "stick_slip_period_s": stick_slip_period(t, stuck),
        "stick_time_fraction": stick_time_fraction(t, stuck),
        "stick_segments": float(len(stick_segments(t, stuck))),
    }
    if tb is not None:
        _, windowed = ssi_windowed(t, omega_b, window_s, tb)
        out["ssi_last_window"] = float(windowed[-1]) if windowed.size else None
        _, cumulative = ssi_cumulative(t, omega_b, tb)
        out["ssi_cumulative"] = float(cumulative[-1]) if cumulative.size else None
    else:
        out["ssi_last_window"] = out["ssi_cumulative"] = None
    amp_theta, amp_omega = limit_cycle_amplitude(t, theta_br, omega_br, tail_s)
    out["limit_cycle_theta_br_rad"] = amp_theta
    out["limit_cycle_omega_br_rad_s"] = amp_omega
    out["omega_b_mean_tail_rad_s"] = float(np.mean(np.asarray(omega_b)[t >= t[-1] - tail_s]))
    if setpoint_rad_s is not None:
        out["settling_time_bit_s"] = settling_time(t, omega_b, setpoint_rad_s, band_rad_s)
        out["settling_time_turntable_s"] = settling_time(t, omega_r, setpoint_rad_s, band_rad_s)
    return out
