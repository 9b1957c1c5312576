"""Event-located fixed-step integration of the piecewise-smooth model.

The model is smooth within a phase (stick, or slip in one direction) and
switches at two kinds of event:

* **stick entry**: a slipping bit's velocity reaches zero; if then
  ``|T_eb| < T_sb`` the bit sticks, otherwise it reverses;
* **breakaway**: a stuck bit's driving torque reaches ``±T_sb``.

Each output step of fixed length ``dt`` (the real-time/control period) is
covered by classical RK4 sub-steps of at most ``max_step``.  When an event
function changes sign inside a sub-step, the event time is located by the
Illinois (regula falsi) method on the RK4 solution from the sub-step start,
the phase is switched there and integration resumes from the event.  Within
each smooth piece the method keeps its 4th order, so stick durations and
stick-slip periods converge at 4th order instead of the 1st order a
fixed step that ignores events gives.

The Karnopp band ``D_v`` is the zero-velocity tolerance: a state whose bit
speed is below it is "at rest" when a phase is classified (at start or when
the state is set from outside).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from drillstring_sim.errors import ParameterError
from drillstring_sim.model import DRIVE_MODES, driving_torque, make_rhs
from drillstring_sim.parameters import PlantParameters

#: Event kinds reported by :func:`advance`.
STICK = "stick"
SLIP = "slip"
REVERSAL = "reversal"

_TIME_TOL = 1e-12  # event-time bracket width at which the Illinois search stops [s]
_MAX_EVENTS_PER_STEP = 64


@dataclass(frozen=True)
class IntegratorState:
    """Complete integrator state: time, model state and phase."""

    t: float
    x: tuple[float, float, float, float]
    stuck: bool
    direction: float  # +1/-1: direction of the current (or last) slip


def classify(t: float, x, p: PlantParameters, drive_mode: str, u: float = 0.0) -> IntegratorState:
    """Phase of a state given from outside (initial condition, reset).

    A bit inside the band ``|ω_b| < D_v`` with ``|T_eb| < T_sb`` is stuck;
    otherwise it slips in the direction of its velocity, or of ``T_eb`` when
    at rest.
    """
    tr, wr, tb, wb = (float(v) for v in x)
    if drive_mode == "velocity":
        wr = float(u)
    T_eb = driving_torque(tr, wr, tb, wb, p)
    if abs(wb) < p.D_v:
        wb = 0.0
        if abs(T_eb) < p.T_sb:
            return IntegratorState(t, (tr, wr, tb, 0.0), True, 1.0)
        return IntegratorState(t, (tr, wr, tb, 0.0), False, 1.0 if T_eb >= 0 else -1.0)
    return IntegratorState(t, (tr, wr, tb, wb), False, 1.0 if wb > 0 else -1.0)


def _rk4(rhs, x, h):
    x0, x1, x2, x3 = x
    a0, a1, a2, a3 = rhs(x0, x1, x2, x3)
    hh = 0.5 * h
    b0, b1, b2, b3 = rhs(x0 + hh * a0, x1 + hh * a1, x2 + hh * a2, x3 + hh * a3)
    c0, c1, c2, c3 = rhs(x0 + hh * b0, x1 + hh * b1, x2 + hh * b2, x3 + hh * b3)
    d0, d1, d2, d3 = rhs(x0 + h * c0, x1 + h * c1, x2 + h * c2, x3 + h * c3)
    h6 = h / 6.0
    return (x0 + h6 * (a0 + 2.0 * (b0 + c0) + d0),
            x1 + h6 * (a1 + 2.0 * (b1 + c1) + d1),
            x2 + h6 * (a2 + 2.0 * (b2 + c2) + d2),
            x3 + h6 * (a3 + 2.0 * (b3 + c3) + d3))


def _locate(rhs, x, h, g, g_start, g_end):
    """Event in (0, h]: returns (tau, state) with the state on the post-event side."""
    lo, hi = 0.0, h
    g_lo, g_hi = g_start, g_end
    x_hi = _rk4(rhs, x, h)
    side = 0
    while hi - lo > _TIME_TOL:
        if g_lo == g_hi:
            break
        tau = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
        if not lo < tau < hi:
            tau = 0.5 * (lo + hi)
        x_tau = _rk4(rhs, x, tau)
        g_tau = g(x_tau)
        if g_tau < 0.0:
            hi, g_hi, x_hi = tau, g_tau, x_tau
            if side == -1:
                g_lo *= 0.5
            side = -1
        else:
            lo, g_lo = tau, g_tau
            if side == 1:
                g_hi *= 0.5
            side = 1
        if g_tau == 0.0:
            hi, x_hi = tau, x_tau
            break
    return hi, x_hi


def advance(state: IntegratorState, u: float, dt: float, p: PlantParameters,
            drive_mode: str = "torque", max_step: float = 0.01):
    """Advance ``state`` by ``dt`` seconds under a constant input ``u``.

    ``u`` is the motor torque [N·m] in torque mode, the turntable velocity
    [rad/s] in velocity mode (applied as a step at the start of the period).
    Returns ``(new_state, events)`` where ``events`` is a list of
    ``(t, kind)`` with kind ``"stick"``, ``"slip"`` (breakaway) or
    ``"reversal"``.
    """
    if drive_mode not in DRIVE_MODES:
        raise ParameterError(f"drive_mode={drive_mode!r}: expected one of {', '.join(DRIVE_MODES)}")
    if not (dt > 0.0 and math.isfinite(dt)):
        raise ParameterError(f"step dt={dt!r}: must be a finite number > 0 s")
    t, x, stuck, direction = state.t, state.x, state.stuck, state.direction
    if drive_mode == "velocity":
        x = (x[0], float(u), x[2], x[3])
    n_sub = max(1, math.ceil(dt / max_step - 1e-9))
    h_nom = dt / n_sub
    T_sb = p.T_sb
    c, k, c_b = p.c, p.k, p.c_b
    events = []
    t_end = t + dt
    remaining = dt
    rhs = make_rhs(p, drive_mode, u, stuck, direction)

    def g_stick(y):  # > 0 while stuck
        return T_sb - abs(c * y[1] + k * (y[0] - y[2]))

    def g_slip(y):  # > 0 while slipping in `direction`
        return direction * y[3]

    g = g_stick if stuck else g_slip
    g_now = g(x)
    while remaining > 1e-15:
        h = h_nom if remaining > h_nom * (1 + 1e-9) else remaining
        x_new = _rk4(rhs, x, h)
        g_new = g(x_new)
        if g_new >= 0.0:
            x, g_now = x_new, g_new
            remaining -= h
            continue
        if len(events) >= _MAX_EVENTS_PER_STEP:
            raise FloatingPointError(
                f"more than {_MAX_EVENTS_PER_STEP} phase changes in one step at t={t_end - remaining:.6f} s"
            )
        tau, x = _locate(rhs, x, h, g, g_now, g_new)
        remaining -= tau
        t_ev = t_end - remaining
        tr, wr, tb, _ = x
        if stuck:
            # breakaway: slip in the direction of the driving torque
            T_eb = driving_torque(tr, wr, tb, 0.0, p)
            stuck, direction = False, (1.0 if T_eb >= 0.0 else -1.0)
            events.append((t_ev, SLIP))
        else:
            x = (tr, wr, tb, 0.0)
            T_eb = driving_torque(tr, wr, tb, 0.0, p)
            if abs(T_eb) < T_sb:
                stuck = True
                events.append((t_ev, STICK))
            else:
                direction = -direction
                events.append((t_ev, REVERSAL))
        rhs = make_rhs(p, drive_mode, u, stuck, direction)
        g = g_stick if stuck else g_slip
        g_now = g(x)
    return IntegratorState(t_end, x, stuck, direction), events
