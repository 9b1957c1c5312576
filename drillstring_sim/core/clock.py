"""Simulated time as a ROS stamp carries it: integer nanoseconds, and the seconds a controller reads back.

A node stamps the state of instant ``t`` with ``round(t · 1e9)`` ns; a controller reads the stamp as
``sec + nanosec · 1e-9``. That is ``t`` to the last bit or two, not always exactly (``k · 0.01`` is not
a whole number of ns in binary). A controller whose law uses time differences (the PID's integral, the
stiff PI's, Z-Torque's) therefore computes last-bit-different commands from the stamp than from ``t``.
The offline loops hand the controller :func:`controller_times`, the stamp's seconds, so an offline run
and a lockstep node run are the same computation; on a chaotic stick-slip run that keeps them equal
over the whole run, not only until the last-bit difference has grown.
"""

from __future__ import annotations

import numpy as np

NS = 1_000_000_000


def time_to_ns(t: float) -> int:
    """The stamp of instant ``t`` [s] in integer ns (nearest)."""
    return int(round(t * 1e9))


def stamp_ns(sec: int, nanosec: int) -> int:
    """A stamp's (sec, nanosec) in integer ns."""
    return int(sec) * NS + int(nanosec)


def stamp_seconds(sec: int, nanosec: int) -> float:
    """A stamp as a controller reads it [s]: ``sec + nanosec · 1e-9``."""
    return sec + nanosec * 1e-9


def controller_time(t: float) -> float:
    """The time [s] a controller reads from the stamp of instant ``t``."""
    sec, nanosec = divmod(time_to_ns(t), NS)
    return stamp_seconds(sec, nanosec)


def controller_times(n: int, dt: float) -> list[float]:
    """:func:`controller_time` of the instants ``0, dt, …, (n-1)·dt`` (vectorised, the same floats)."""
    ns = np.rint(np.arange(n) * dt * 1e9).astype(np.int64)
    sec, nanosec = np.divmod(ns, NS)
    return (sec + nanosec * 1e-9).tolist()
