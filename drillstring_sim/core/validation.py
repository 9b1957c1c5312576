"""Checks shared by the validated, frozen configuration dataclasses.

:class:`~drillstring_sim.core.parameters.PlantParameters`,
:class:`~drillstring_sim.core.plant_settings.PlantSettings`,
:class:`~drillstring_pid.pid.PIDGains` and
:class:`~drillstring_pid.controllers.SpeedPIGains` validate their fields with
these, so one bad value reads the same in all of them::

    parameter K_p=-1.0: must be >= 0
    parameter J_r=0.0: must be > 0 (turntable moment of inertia [kg·m²])
    unknown PID parameter 'Kp' (known: K_p, K_i, ...)

Plain Python (part of the numerical core, no ROS import).  Every check raises
:class:`~drillstring_sim.core.errors.ParameterError` naming the field and its value.
"""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any, Iterable, Mapping, Sequence

from drillstring_sim.core.errors import ParameterError

#: rule → test that the value breaks it (values are numbers, NaN already excluded)
_BROKEN = {
    "finite": lambda v: not math.isfinite(v),
    ">= 0": lambda v: v < 0,
    "> 0": lambda v: v <= 0,
}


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
    number".  ``nan``: NaN passes, for a caller that reports it with
    :func:`require` (``"finite"``) instead.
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


def as_numbers(obj: Any, choices: Mapping[str, Sequence[str]] | None = None, *,
               finite: bool = False) -> None:
    """Check every field of the frozen dataclass ``obj`` in place, in field order.

    A field named in ``choices`` must be one of its options (:func:`choice`);
    any other is replaced by :func:`as_number` of it (``finite`` as there).
    """
    choices = choices or {}
    for f in fields(obj):
        value = getattr(obj, f.name)
        if f.name in choices:
            choice(f.name, value, choices[f.name])
        else:
            object.__setattr__(obj, f.name, as_number(f.name, value, finite=finite))


def require(obj: Any, names: Iterable[str], rule: str, units: Mapping[str, str] | None = None) -> None:
    """Each attribute ``names`` of ``obj`` must be ``"finite"``, ``">= 0"`` or ``"> 0"``.

    The message is "must be <rule>", followed by what the field is in
    parentheses when ``units`` (name → unit, or description and unit) is given.
    """
    broken = _BROKEN[rule]
    for name in names:
        value = getattr(obj, name)
        if broken(value):
            raise invalid(name, value, f"must be {rule}" + (f" ({units[name]})" if units else ""))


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
