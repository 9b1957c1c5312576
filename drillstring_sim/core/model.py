"""Equations of motion of the 2-DOF torsional model (paper eqs. 1, 8, 10, 13-15).

State ``x = (θ_r, ω_r, θ_b, ω_b)`` in rad and rad/s (eq. 9).  The turntable
is driven either by a motor torque ``T_m`` [N·m] (``drive_mode="torque"``) or
by a prescribed velocity ``ω_r`` [rad/s] (``drive_mode="velocity"``, the
paper's §3.2 study); in the latter case ``T_m`` is the torque that holds the
velocity.  The bit is in one of two phases: *stick* (``ω_b = 0``, friction
balances the driving torque) or *slip* in a direction ``±1``.  The bit
friction (eq. 3) and its coefficients come from :mod:`drillstring_sim.core.friction`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from drillstring_sim.core.friction import friction_law, slip_friction
from drillstring_sim.core.parameters import PlantParameters

DRIVE_MODES = ("torque", "velocity")


def driving_torque(theta_r: float, omega_r: float, theta_b: float, omega_b: float,
                   p: PlantParameters) -> float:
    """Torque the string applies at the bit, T_eb (eq. 15) [N·m]."""
    return p.c * (omega_r - omega_b) + p.k * (theta_r - theta_b) - p.c_b * omega_b


def holding_torque(theta_r: float, omega_r: float, theta_b: float, omega_b: float,
                   p: PlantParameters) -> float:
    """Motor torque that keeps ω_r constant (eq. 1 with dω_r/dt = 0) [N·m]."""
    return p.c * (omega_r - omega_b) + p.k * (theta_r - theta_b) + p.c_r * omega_r


def make_phase_accelerations(p: PlantParameters, drive_mode: str, stuck: bool, direction: float):
    """Accelerations ``f(θ_r, ω_r, θ_b, ω_b, u) -> (dω_r/dt, dω_b/dt)`` of one smooth phase (eq. 1).

    With ``dθ_r/dt = ω_r`` and ``dθ_b/dt = ω_b`` this is the first-order
    system of eqs. 8-10.  ``u`` is the motor torque [N·m] in torque mode
    (ignored in velocity mode, where ω_r is held constant).  In the stick
    phase the bit does not move (``ω_b = 0``, friction balances ``T_eb``);
    in the slip phase in ``direction`` (±1) the friction is the Stribeck
    curve of eq. 3, ``s_c + s_d·exp(r·ω_b)`` with the coefficients of
    :meth:`~drillstring_sim.core.friction.FrictionLaw.slip`.  Within a phase the
    function is smooth, so a Runge-Kutta step across it is accurate; phase
    changes are events located by the integrator.  The input is an argument
    (not captured) so one function per phase serves every control period.
    """
    c, k, c_r, c_b = p.c, p.k, p.c_r, p.c_b
    inv_Jr, inv_Jb = 1.0 / p.J_r, 1.0 / p.J_b
    torque = drive_mode == "torque"
    if stuck:
        if torque:
            def accelerations(tr, wr, tb, wb, u):
                return (u - (c + c_r) * wr - k * (tr - tb)) * inv_Jr, 0.0
        else:
            def accelerations(tr, wr, tb, wb, u):
                return 0.0, 0.0
        return accelerations
    # slip friction s_cb + s_db·exp(rate·ω_b) (friction.slip_friction, inlined with its constants)
    s_cb, s_db, rate = friction_law(p).slip(direction)
    exp = math.exp
    if torque:
        def accelerations(tr, wr, tb, wb, u):
            t_s = c * (wr - wb) + k * (tr - tb)
            return ((u - t_s - c_r * wr) * inv_Jr,
                    (t_s - c_b * wb - s_cb - s_db * exp(rate * wb)) * inv_Jb)
    else:
        def accelerations(tr, wr, tb, wb, u):
            t_s = c * (wr - wb) + k * (tr - tb)
            return 0.0, (t_s - c_b * wb - s_cb - s_db * exp(rate * wb)) * inv_Jb
    return accelerations


def make_rhs(p: PlantParameters, drive_mode: str, u: float, stuck: bool, direction: float):
    """Right-hand side ``f(θ_r, ω_r, θ_b, ω_b) -> derivatives`` for one smooth phase.

    The first-order form of :func:`make_phase_accelerations` with the input
    ``u`` fixed (``dθ_b/dt = 0`` while stuck).
    """
    accelerations = make_phase_accelerations(p, drive_mode, stuck, direction)

    def rhs(tr, wr, tb, wb):
        dwr, dwb = accelerations(tr, wr, tb, wb, u)
        return wr, dwr, (0.0 if stuck else wb), dwb
    return rhs


class PlantOutputs(NamedTuple):
    """Every quantity the paper plots, at one instant (SI units).

    ``T_m`` is the motor torque in force at ``t`` (in torque mode the command
    held since the last control period; in velocity mode the torque that holds
    the prescribed velocity).
    """

    t: float
    theta_r: float
    omega_r: float
    theta_b: float
    omega_b: float
    alpha_b: float
    T_m: float
    T_eb: float
    T_fb: float
    stuck: bool

    @property
    def theta_br(self) -> float:
        """Relative angle θ_b − θ_r (eq. 14) [rad]."""
        return self.theta_b - self.theta_r

    @property
    def omega_br(self) -> float:
        """Relative velocity ω_b − ω_r (eq. 14) [rad/s]."""
        return self.omega_b - self.omega_r


def make_outputs(p: PlantParameters, drive_mode: str):
    """A fast ``outputs(t, x, stuck, direction, u) -> PlantOutputs`` for fixed ``p``.

    Same quantities as :func:`outputs` (eqs. 13, 15, 3) with the parameter
    look-ups done once, for loops that evaluate the outputs every period.
    """
    c, k, c_r, c_b = p.c, p.k, p.c_r, p.c_b
    inv_Jb = 1.0 / p.J_b
    law = friction_law(p)
    forward, backward = law.slip(1.0), law.slip(-1.0)  # friction.slip_friction's constants
    torque = drive_mode == "torque"
    exp = math.exp
    new = tuple.__new__  # PlantOutputs(...) without the keyword-argument wrapper (hot loop)

    def out(t, x, stuck, direction, u):
        tr, wr, tb, wb = x
        t_s = c * (wr - wb) + k * (tr - tb)
        T_eb = t_s - c_b * wb
        if stuck:
            T_fb, alpha_b = T_eb, 0.0
        else:
            s_c, s_d, rate = forward if direction > 0.0 else backward
            T_fb = s_c + s_d * exp(rate * wb)  # friction.slip_friction
            alpha_b = (T_eb - T_fb) * inv_Jb
        T_m = u if torque else t_s + c_r * wr
        return new(PlantOutputs, (t, tr, wr, tb, wb, alpha_b, T_m, T_eb, T_fb, stuck))
    return out


def output_columns(p: PlantParameters, drive_mode: str, x, stuck, direction, u) -> dict:
    """:func:`make_outputs` for many instants at once: the derived columns as numpy arrays.

    ``x`` is an ``(n, 4)`` array of states, ``stuck``, ``direction`` and ``u``
    are length-``n`` arrays (or scalars).  Returns ``{"alpha_b", "T_m",
    "T_eb", "T_fb"}`` computed with the same operation order as
    :func:`make_outputs` (values agree to the last bit, up to numpy's
    ``exp`` versus ``math.exp``).
    """
    c, k, c_r, c_b = p.c, p.k, p.c_r, p.c_b
    inv_Jb = 1.0 / p.J_b
    tr, wr, tb, wb = np.asarray(x, dtype=float).T
    stuck = np.asarray(stuck, dtype=bool)
    t_s = c * (wr - wb) + k * (tr - tb)
    T_eb = t_s - c_b * wb
    slipping = slip_friction(wb, np.asarray(direction, dtype=float), friction_law(p))
    T_fb = np.where(stuck, T_eb, slipping)
    alpha_b = np.where(stuck, 0.0, (T_eb - slipping) * inv_Jb)
    T_m = np.broadcast_to(np.asarray(u, dtype=float), T_eb.shape) if drive_mode == "torque" else t_s + c_r * wr
    return {"alpha_b": alpha_b, "T_m": np.array(T_m, dtype=float), "T_eb": T_eb, "T_fb": T_fb}


def outputs(t: float, x: tuple[float, float, float, float], stuck: bool, direction: float,
            u: float, p: PlantParameters, drive_mode: str) -> PlantOutputs:
    """Derived quantities (eqs. 13, 15, 3) of state ``x`` under input ``u``."""
    return make_outputs(p, drive_mode)(t, x, stuck, direction, u)
