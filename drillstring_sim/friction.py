"""Bit friction: the Karnopp stick band with Stribeck decay (paper eqs. 3, 16, 18).

All torques in N·m, velocities in rad/s.  ``T_eb`` is the driving torque the
string applies at the bit (eq. 15).  A bit inside the zero-velocity band
``|ω_b| < D_v`` sticks while ``|T_eb| < T_sb``; the friction then balances the
driving torque exactly.  Outside the band the friction opposes the motion with
the Stribeck curve ``R_b·W_ob·[μ_cb + (μ_sb − μ_cb)·exp(−γ|ω_b|/v_f)]``, which
falls from ``T_sb`` at rest to ``T_cb`` at speed.  ``W_ob = 0`` is the
frictionless case of eq. 17 (bit off bottom); ``μ_sb = μ_cb`` is eq. 18.
"""

from __future__ import annotations

import math

import numpy as np

from drillstring_sim.parameters import PlantParameters


def slip_friction(omega_b: float, direction: float, p: PlantParameters) -> float:
    """Friction torque of a slipping bit moving in ``direction`` (±1) [N·m].

    The sign is taken from ``direction`` rather than from ``omega_b`` so the
    function stays smooth while an integrator steps a little past a zero
    crossing it is about to locate.
    """
    speed = direction * omega_b
    return direction * p.R_b * p.W_ob * (
        p.mu_cb + (p.mu_sb - p.mu_cb) * math.exp(-p.gamma * speed / p.v_f)
    )


def friction_torque(omega_b, T_eb, p: PlantParameters):
    """The full friction law of eq. 3 for scalars or arrays [N·m].

    Returns the friction torque T_fb for bit velocity ``omega_b`` and driving
    torque ``T_eb``, correct in both directions of rotation.
    """
    omega_b = np.asarray(omega_b, dtype=float)
    T_eb = np.asarray(T_eb, dtype=float)
    in_band = np.abs(omega_b) < p.D_v
    stuck = in_band & (np.abs(T_eb) < p.T_sb)
    breakaway = in_band & ~stuck
    slipping = p.R_b * p.W_ob * (
        p.mu_cb + (p.mu_sb - p.mu_cb) * np.exp(-p.gamma * np.abs(omega_b) / p.v_f)
    ) * np.sign(omega_b)
    out = np.where(stuck, T_eb, np.where(breakaway, p.T_sb * np.sign(T_eb), slipping))
    return out[()] if out.ndim == 0 else out


def is_stuck(omega_b, T_eb, p: PlantParameters):
    """True where the bit is in the stick phase (inside the band, below T_sb)."""
    result = (np.abs(np.asarray(omega_b)) < p.D_v) & (np.abs(np.asarray(T_eb)) < p.T_sb)
    return result[()] if np.ndim(result) == 0 else result
