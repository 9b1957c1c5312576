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

:class:`Stepper` builds the RK4 step of each phase once for a parameter
set; :func:`advance` uses a cached one, and tight loops (the offline
:func:`~drillstring_sim.core.simulation.simulate`) call :meth:`Stepper.step` on
the unpacked state.  The hot phase of torque-driven runs, slip, has its RK4
step written out in one function (:func:`_slip_rk4_torque`, the same
arithmetic as :func:`_rk4` on its accelerations, without the four calls).

The friction law, its coefficients, the event functions and the decisions
taken at an event (stick or reverse, direction of a breakaway) come from
:mod:`drillstring_sim.core.friction`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

from drillstring_sim.core.errors import ParameterError
from drillstring_sim.core.friction import at_rest, breakaway_direction, friction_law, phase_event_functions, sticks
from drillstring_sim.core.model import DRIVE_MODES, driving_torque, make_phase_accelerations
from drillstring_sim.core.parameters import PlantParameters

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
    law = friction_law(p)
    if at_rest(wb, law):
        if sticks(T_eb, law):
            return IntegratorState(t, (tr, wr, tb, 0.0), True, 1.0)
        return IntegratorState(t, (tr, wr, tb, 0.0), False, breakaway_direction(T_eb))
    return IntegratorState(t, (tr, wr, tb, wb), False, 1.0 if wb > 0 else -1.0)


def _rk4(accelerations, x, h, u):
    """One classical RK4 step of length ``h`` from ``x = (θ_r, ω_r, θ_b, ω_b)``.

    The stage derivatives of the angles are the stage velocities, so only
    the phase's ``accelerations`` are evaluated (4 times).
    """
    x0, x1, x2, x3 = x
    hh = 0.5 * h
    a1, a3 = accelerations(x0, x1, x2, x3, u)
    b0, b2 = x1 + hh * a1, x3 + hh * a3
    b1, b3 = accelerations(x0 + hh * x1, b0, x2 + hh * x3, b2, u)
    c0, c2 = x1 + hh * b1, x3 + hh * b3
    c1, c3 = accelerations(x0 + hh * b0, c0, x2 + hh * b2, c2, u)
    d0, d2 = x1 + h * c1, x3 + h * c3
    d1, d3 = accelerations(x0 + h * c0, d0, x2 + h * c2, d2, u)
    h6 = h / 6.0
    return (x0 + h6 * (x1 + 2.0 * (b0 + c0) + d0),
            x1 + h6 * (a1 + 2.0 * (b1 + c1) + d1),
            x2 + h6 * (x3 + 2.0 * (b2 + c2) + d2),
            x3 + h6 * (a3 + 2.0 * (b3 + c3) + d3))


def _slip_rk4_torque(p: PlantParameters, direction: float):
    """``rk4(x, h, u)``: :func:`_rk4` of the torque-driven slip phase in ``direction``, fused.

    The accelerations of :func:`~drillstring_sim.core.model.make_phase_accelerations`
    (eq. 1 with the Stribeck friction of eq. 3, ``s_cb + s_db·exp(rate·ω_b)``
    with the constants of :meth:`~drillstring_sim.core.friction.FrictionLaw.slip`)
    are written out at each of the four stages, in the same operation
    order, so the result is bit-identical to ``_rk4(make_phase_accelerations(p,
    "torque", False, direction), x, h, u)`` (a test checks it) at about two
    thirds of the cost.
    """
    c, k, c_r, c_b = p.c, p.k, p.c_r, p.c_b
    inv_Jr, inv_Jb = 1.0 / p.J_r, 1.0 / p.J_b
    s_cb, s_db, rate = friction_law(p).slip(direction)  # slip friction s_cb + s_db·exp(rate·ω_b)
    exp = math.exp

    def rk4(x, h, u):
        x0, x1, x2, x3 = x
        hh = 0.5 * h
        # stage 1 at x; t_s is the string torque c·(ω_r − ω_b) + k·(θ_r − θ_b)
        t_s = c * (x1 - x3) + k * (x0 - x2)
        a1 = (u - t_s - c_r * x1) * inv_Jr
        a3 = (t_s - c_b * x3 - s_cb - s_db * exp(rate * x3)) * inv_Jb
        b0, b2 = x1 + hh * a1, x3 + hh * a3
        # stage 2 at (x0 + hh·x1, b0, x2 + hh·x3, b2)
        t_s = c * (b0 - b2) + k * ((x0 + hh * x1) - (x2 + hh * x3))
        b1 = (u - t_s - c_r * b0) * inv_Jr
        b3 = (t_s - c_b * b2 - s_cb - s_db * exp(rate * b2)) * inv_Jb
        c0, c2 = x1 + hh * b1, x3 + hh * b3
        # stage 3 at (x0 + hh·b0, c0, x2 + hh·b2, c2)
        t_s = c * (c0 - c2) + k * ((x0 + hh * b0) - (x2 + hh * b2))
        c1 = (u - t_s - c_r * c0) * inv_Jr
        c3 = (t_s - c_b * c2 - s_cb - s_db * exp(rate * c2)) * inv_Jb
        d0, d2 = x1 + h * c1, x3 + h * c3
        # stage 4 at (x0 + h·c0, d0, x2 + h·c2, d2)
        t_s = c * (d0 - d2) + k * ((x0 + h * c0) - (x2 + h * c2))
        d1 = (u - t_s - c_r * d0) * inv_Jr
        d3 = (t_s - c_b * d2 - s_cb - s_db * exp(rate * d2)) * inv_Jb
        h6 = h / 6.0
        return (x0 + h6 * (x1 + 2.0 * (b0 + c0) + d0),
                x1 + h6 * (a1 + 2.0 * (b1 + c1) + d1),
                x2 + h6 * (x3 + 2.0 * (b2 + c2) + d2),
                x3 + h6 * (a3 + 2.0 * (b3 + c3) + d3))
    return rk4


def locate_event(step, x, h, g, g_start, g_end):
    """Event in (0, h]: returns (tau, state) with the state on the post-event side.

    ``step(x, tau)`` advances the state ``x`` by ``tau`` within the phase; ``g`` is the event function,
    ``g_start`` > 0 its value at ``x`` and ``g_end`` < 0 after the full ``h``.  Illinois regula falsi
    to a time tolerance of 1e-12 s.
    """
    lo, hi = 0.0, h
    g_lo, g_hi = g_start, g_end
    x_hi = step(x, h)
    side = 0
    while hi - lo > _TIME_TOL:
        if g_lo == g_hi:
            break
        tau = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
        if not lo < tau < hi:
            tau = 0.5 * (lo + hi)
        x_tau = step(x, tau)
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


class Stepper:
    """:func:`advance` bound to one parameter set, drive mode and sub-step bound.

    The RK4 step and the event function of each phase (stick, slip
    forwards, slip backwards) are built once here, so a loop over many
    control periods pays only for the RK4 steps themselves.
    """

    def __init__(self, p: PlantParameters, drive_mode: str = "torque", max_step: float = 0.01):
        if drive_mode not in DRIVE_MODES:
            raise ParameterError(f"drive_mode={drive_mode!r}: expected one of {', '.join(DRIVE_MODES)}")
        if isinstance(max_step, bool) or not isinstance(max_step, (int, float)) or not (
                math.isfinite(max_step) and max_step > 0.0):
            raise ParameterError(f"max_step={max_step!r}: must be a finite number > 0 s")
        self.p, self.drive_mode, self.max_step = p, drive_mode, float(max_step)
        self.velocity_drive = drive_mode == "velocity"
        self._law = friction_law(p)
        self._sub = (None, 1, 0.0)  # (dt, number, length) of the last dt's sub-steps: one attribute, thread-safe
        # > 0 while stuck (|T_eb| < T_sb), slipping forwards, slipping backwards
        g_stick, g_forward, g_backward = phase_event_functions(self._law, p.c, p.k)

        def rk4_of(stuck, direction):  # rk4(x, h, u) of one phase
            if drive_mode == "torque" and not stuck:
                return _slip_rk4_torque(p, direction)
            return functools.partial(_rk4, make_phase_accelerations(p, drive_mode, stuck, direction))

        # (RK4 step, event function) of each phase
        self._stick = (rk4_of(True, 1.0), g_stick)
        self._forward = (rk4_of(False, 1.0), g_forward)
        self._backward = (rk4_of(False, -1.0), g_backward)

    def _phase(self, stuck: bool, direction: float):
        if stuck:
            return self._stick
        return self._forward if direction > 0.0 else self._backward

    def _sub_steps(self, dt: float) -> tuple[float, int, float]:
        """``(dt, number, nominal length)`` of the RK4 sub-steps covering ``dt`` (cached)."""
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ParameterError(f"step dt={dt!r}: must be a finite number > 0 s")
        n_sub = max(1, math.ceil(dt / self.max_step - 1e-9))
        self._sub = sub = (dt, n_sub, dt / n_sub)
        return sub

    def advance(self, state: IntegratorState, u: float, dt: float):
        """Advance ``state`` by ``dt`` seconds under a constant input ``u``; see :func:`advance`."""
        t, x, stuck, direction, events = self.step(state.t, state.x, state.stuck, state.direction, u, dt)
        return IntegratorState(t, x, stuck, direction), events

    def step(self, t: float, x, stuck: bool, direction: float, u: float, dt: float):
        """:meth:`advance` on the unpacked state, for tight loops.

        Returns ``(t + dt, x, stuck, direction, events)``.
        """
        sub = self._sub
        if sub[0] != dt:  # also true for NaN
            sub = self._sub_steps(dt)
        _, n_sub, h_nom = sub
        if self.velocity_drive:
            x = (x[0], float(u), x[2], x[3])
        rk4, g = self._stick if stuck else (self._forward if direction > 0.0 else self._backward)
        if n_sub == 1:  # the common case: one RK4 step, no event (same arithmetic as the loop below)
            x_new = rk4(x, dt, u)
            if g(x_new) >= 0.0:
                return t + dt, x_new, stuck, direction, []
        events = []
        t_end = t + dt
        remaining = dt
        g_now = None  # event function at x, evaluated only when an event needs locating
        while remaining > 1e-15:
            h = h_nom if remaining > h_nom * (1 + 1e-9) else remaining
            x_new = rk4(x, h, u)
            g_new = g(x_new)
            if g_new >= 0.0:
                x, g_now = x_new, g_new
                remaining -= h
                continue
            if len(events) >= _MAX_EVENTS_PER_STEP:
                raise FloatingPointError(
                    f"more than {_MAX_EVENTS_PER_STEP} phase changes in one step at t={t_end - remaining:.6f} s"
                )
            tau, x = locate_event(lambda x0, tau: rk4(x0, tau, u), x, h, g, g(x) if g_now is None else g_now,
                                  g_new)
            remaining -= tau
            t_ev = t_end - remaining
            tr, wr, tb, _ = x
            if stuck:
                # breakaway: slip in the direction of the driving torque
                T_eb = driving_torque(tr, wr, tb, 0.0, self.p)
                stuck, direction = False, breakaway_direction(T_eb)
                events.append((t_ev, SLIP))
            else:
                x = (tr, wr, tb, 0.0)
                T_eb = driving_torque(tr, wr, tb, 0.0, self.p)
                if sticks(T_eb, self._law):
                    stuck = True
                    events.append((t_ev, STICK))
                else:
                    direction = -direction
                    events.append((t_ev, REVERSAL))
            rk4, g = self._phase(stuck, direction)
            g_now = g(x)
        return t_end, x, stuck, direction, events


@functools.lru_cache(maxsize=32)
def _stepper(p: PlantParameters, drive_mode: str, max_step: float) -> Stepper:
    return Stepper(p, drive_mode, max_step)


def advance(state: IntegratorState, u: float, dt: float, p: PlantParameters,
            drive_mode: str = "torque", max_step: float = 0.01):
    """Advance ``state`` by ``dt`` seconds under a constant input ``u``.

    ``u`` is the motor torque [N·m] in torque mode, the turntable velocity
    [rad/s] in velocity mode (applied as a step at the start of the period).
    Returns ``(new_state, events)`` where ``events`` is a list of
    ``(t, kind)`` with kind ``"stick"``, ``"slip"`` (breakaway) or
    ``"reversal"``.  Loops over many periods can hold a :class:`Stepper`
    instead (same result, without the cache look-up).
    """
    if drive_mode not in DRIVE_MODES:
        raise ParameterError(f"drive_mode={drive_mode!r}: expected one of {', '.join(DRIVE_MODES)}")
    return _stepper(p, drive_mode, max_step).advance(state, u, dt)
