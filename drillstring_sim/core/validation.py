"""Checks shared by the validated, frozen configuration dataclasses.

:class:`~drillstring_sim.core.parameters.PlantParameters`,
:class:`~drillstring_sim.core.plant_settings.PlantSettings`,
:class:`~drillstring_pid.pid.PIDGains` and
:class:`~drillstring_pid.controllers.SpeedPIGains` validate their fields with
these (through :mod:`drillstring_sim.core.schema`, whose rules they check), so one bad value reads
the same in all of them::

    parameter K_p=-1.0: must be >= 0
    parameter J_r=0.0: must be > 0 (turntable moment of inertia [kg·m²])
    unknown PID parameter 'Kp' (known: K_p, K_i, ...)

Plain Python (part of the numerical core, no ROS import).  Every check raises
:class:`~drillstring_sim.core.errors.ParameterError` naming the field and its value.
"""

from __future__ import annotations

import math
from typing import Any, Iterable, Sequence

from drillstring_sim.core.errors import ParameterError

def invalid(name: str, value: Any, problem: str, *others: str) -> ParameterError:
    """The error "parameter NAME=VALUE: PROBLEM" about parameter ``name``.

    ``others``: further parameters the problem involves ("must be below u_max_nm=...").
    """
    return ParameterError(f"parameter {name}={value!r}: {problem}", names=(name, *others), problem=problem)


def as_number(name: str, value: Any, units: str | None = None, *, finite: bool = False,
              nan: bool = False) -> float:
    """``value`` as a float; a bool, a non-number or NaN is "expected a number".

    ``units`` (what the value is, e.g. "Stribeck decay constant [1]") are named
    in that message in parentheses.
    ``finite``: ±inf is rejected too and the message is "expected a finite
    number".  ``nan``: NaN passes, for a caller that reports it itself
    (the schema's "must be finite").
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        bad = True
    elif finite:
        bad = not math.isfinite(value)
    else:
        bad = math.isnan(value) and not nan
    if bad:
        expected = "a finite number" if finite else "a number"
        raise invalid(name, value, f"expected {expected}" + (f" ({units})" if units else ""))
    return float(value)


def require_below(obj: Any, low: str, high: str) -> None:
    """Attribute ``low`` of ``obj`` must be strictly below attribute ``high``."""
    lo, hi = getattr(obj, low), getattr(obj, high)
    if not lo < hi:
        raise invalid(low, lo, f"must be below {high}={hi!r}", high)


def choice(name: str, value: Any, options: Sequence[str]) -> Any:
    """``value``, which must be one of ``options`` ("expected one of a, b")."""
    if value not in options:
        raise invalid(name, value, f"expected one of {', '.join(options)}")
    return value


def reject_unknown(what: str, values: Iterable[str], known: Sequence[str]) -> None:
    """No name in ``values`` may be outside ``known``: the first unknown (sorted) is named.

    ``what`` says what the names are ("model parameter", "plant setting");
    ``known`` is listed in its order.
    """
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise ParameterError(f"unknown {what} {unknown[0]!r} (known: {', '.join(known)})")
