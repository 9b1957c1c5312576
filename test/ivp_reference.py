"""Tight-tolerance reference solutions with scipy ``solve_ivp`` (tests and benchmarks only).

Written from the paper's equations (1), (3)/(16) and (21), independently of
``drillstring_sim.core.integrator`` / ``model``: only the parameter values are
taken from :class:`~drillstring_sim.core.parameters.PlantParameters`.

The model is integrated phase by phase.  Each phase is smooth:

* **slip** in direction ``d = ±1``: eq. (1) with the Stribeck friction
  ``T_fb = d·R_b·W_ob·[μ_cb + (μ_sb − μ_cb)·exp(−γ·|ω_b|/v_f)]``;
  the terminal event is ``ω_b = 0`` (crossed against ``d``);
* **stick**: ``ω_b = 0``, ``θ_b`` constant, the friction balances the
  driving torque ``T_eb = c·(ω_r − ω_b) + k·(θ_r − θ_b) − c_b·ω_b``;
  the terminal events are ``T_eb = ±T_sb``.

At ``ω_b = 0`` the bit sticks if ``|T_eb| < T_sb`` and reverses otherwise;
at ``|T_eb| = T_sb`` it breaks away in the direction of ``T_eb``.  Event
times come from ``solve_ivp``'s root finder on the dense output (DOP853,
``rtol = atol = 1e-11``), and integration restarts at each event with the
new phase.

Drives: prescribed turntable velocity (``ω̇_r = 0``), constant motor torque,
or the paper's PID (eq. 21) **sampled at the control period with a
zero-order hold**, which is the controller the project runs (offline and
over ROS).  Each control period is then one smooth-input interval that the
reference integrates on its own, so the comparison measures only the
integration error of the plant, not a difference between a continuous and a
sampled controller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

RTOL = 1e-11
ATOL = 1e-11


@dataclass
class Reference:
    """Samples on the control grid plus the located phase events."""

    t: np.ndarray
    x: np.ndarray  # (n, 4): theta_r, omega_r, theta_b, omega_b
    stuck: np.ndarray
    breakaways: list = field(default_factory=list)  # times [s] a stuck bit starts to slip
    stick_entries: list = field(default_factory=list)  # times [s] a slipping bit sticks

    @property
    def omega_r(self):
        return self.x[:, 1]

    @property
    def omega_b(self):
        return self.x[:, 3]


class _Plant:
    def __init__(self, p, drive_mode):
        self.p = p
        self.velocity_drive = drive_mode == "velocity"
        self.T_sb = p.mu_sb * p.R_b * p.W_ob

    def T_eb(self, y):
        p = self.p
        return p.c * (y[1] - y[3]) + p.k * (y[0] - y[2]) - p.c_b * y[3]

    def rhs(self, stuck, d, u):
        p = self.p

        def f(t, y):
            th_r, w_r, th_b, w_b = y
            if stuck:
                w_b = 0.0
            twist = p.c * (w_r - w_b) + p.k * (th_r - th_b)
            if self.velocity_drive:
                dw_r = 0.0
            else:
                dw_r = (u - twist - p.c_r * w_r) / p.J_r
            if stuck:
                return [w_r, dw_r, 0.0, 0.0]
            T_fb = d * p.R_b * p.W_ob * (p.mu_cb + (p.mu_sb - p.mu_cb) * math.exp(-p.gamma * abs(w_b) / p.v_f))
            return [w_r, dw_r, w_b, (twist - p.c_b * w_b - T_fb) / p.J_b]
        return f

    def events(self, stuck, d):
        if stuck:
            def up(t, y):
                return self.T_eb((y[0], y[1], y[2], 0.0)) - self.T_sb

            def down(t, y):
                return self.T_eb((y[0], y[1], y[2], 0.0)) + self.T_sb
            up.terminal = down.terminal = True
            up.direction, down.direction = 1.0, -1.0
            return [up, down]

        def rest(t, y):
            return y[3]
        rest.terminal = True
        rest.direction = -d
        return [rest]

    def classify(self, y):
        """Phase of a state given from outside: ``(stuck, direction)``."""
        if y[3] != 0.0:
            return False, math.copysign(1.0, y[3])
        T = self.T_eb(y)
        return (abs(T) < self.T_sb), (1.0 if T >= 0 else -1.0)


def _integrate_interval(plant, y, t0, t1, stuck, d, u, ref, max_events=1000):
    """Integrate [t0, t1] under input ``u`` through every phase change; returns (y, stuck, d)."""
    t = t0
    for _ in range(max_events):
        if t1 - t <= 0.0:
            return y, stuck, d
        sol = solve_ivp(plant.rhs(stuck, d, u), (t, t1), y, method="DOP853", rtol=RTOL, atol=ATOL,
                        events=plant.events(stuck, d))
        if sol.status == -1:
            raise RuntimeError(sol.message)
        if sol.status == 0:  # reached t1 without an event
            return sol.y[:, -1].copy(), stuck, d
        hit = [i for i, te in enumerate(sol.t_events) if te.size]
        i = hit[0]
        t = float(sol.t_events[i][0])
        y = sol.y_events[i][0].copy()
        if stuck:  # breakaway in the direction of the driving torque
            y[3] = 0.0
            stuck, d = False, (1.0 if i == 0 else -1.0)
            ref.breakaways.append(t)
        else:  # the bit came to rest: stick, or reverse if the torque exceeds T_sb
            y[3] = 0.0
            if abs(plant.T_eb(y)) < plant.T_sb:
                stuck = True
                ref.stick_entries.append(t)
            else:
                d = -d
    raise RuntimeError(f"more than {max_events} events in [{t0}, {t1}]")


def reference_open_loop(p, duration_s, drive_mode="velocity", command=5.0, dt=0.01, x0=(0.0, 0.0, 0.0, 0.0)):
    """Constant torque [N·m] or prescribed turntable velocity [rad/s], sampled every ``dt``."""
    plant = _Plant(p, drive_mode)
    y = np.array(x0, dtype=float)
    if drive_mode == "velocity":
        y[1] = command
    stuck, d = plant.classify(y)
    if stuck:
        y[3] = 0.0
    n = int(round(duration_s / dt))
    ref = Reference(np.arange(n + 1) * dt, np.zeros((n + 1, 4)), np.zeros(n + 1, bool))
    ref.x[0], ref.stuck[0] = y, stuck
    # One solve per phase over the whole run, sampled on the grid from the dense output.
    t_grid = ref.t
    t = 0.0
    filled = 1
    while filled <= n:
        sol = solve_ivp(plant.rhs(stuck, d, command), (t, t_grid[-1]), y, method="DOP853", rtol=RTOL,
                        atol=ATOL, events=plant.events(stuck, d), dense_output=True)
        if sol.status == -1:
            raise RuntimeError(sol.message)
        t_stop = float(sol.t[-1])
        last = n if sol.status == 0 else int(np.searchsorted(t_grid, t_stop, side="right")) - 1
        if last >= filled:
            ref.x[filled:last + 1] = sol.sol(t_grid[filled:last + 1]).T
            ref.stuck[filled:last + 1] = stuck
            if stuck:
                ref.x[filled:last + 1, 3] = 0.0
            filled = last + 1
        if sol.status == 0:
            break
        hit = [i for i, te in enumerate(sol.t_events) if te.size][0]
        t = float(sol.t_events[hit][0])
        y = sol.y_events[hit][0].copy()
        y[3] = 0.0
        if stuck:
            stuck, d = False, (1.0 if hit == 0 else -1.0)
            ref.breakaways.append(t)
        elif abs(plant.T_eb(y)) < plant.T_sb:
            stuck = True
            ref.stick_entries.append(t)
        else:
            d = -d
    return ref


def reference_pid(p, duration_s, gains, dt=0.01, x0=(0.0, 0.0, 0.0, 0.0)):
    """The paper's PID (eq. 21) sampled every ``dt`` with a zero-order hold, torque drive.

    ``U_k = K_p·(Ω − ω_b,k) + I_k + K_d·(ω_r,k − ω_b,k)``,
    ``I_{k+1} = I_k + K_i·(Ω − ω_r,k)·dt`` (left rectangle: the error of a
    sample is held until the next one).
    """
    plant = _Plant(p, "torque")
    y = np.array(x0, dtype=float)
    stuck, d = plant.classify(y)
    n = int(round(duration_s / dt))
    ref = Reference(np.arange(n + 1) * dt, np.zeros((n + 1, 4)), np.zeros(n + 1, bool))
    integral = 0.0
    W = gains.setpoint_rad_s
    for i in range(n + 1):
        ref.x[i], ref.stuck[i] = y, stuck
        if i == n:
            break
        w_r, w_b = y[1], y[3]
        u = gains.K_p * (W - w_b) + integral + gains.K_d * (w_r - w_b)
        integral += gains.K_i * (W - w_r) * dt
        y, stuck, d = _integrate_interval(plant, y, i * dt, (i + 1) * dt, stuck, d, u, ref)
    return ref
