"""A shorter control period when the slaves need one (``design`` for arms).

Theorem 1 is continuous-time; the sampled loop must also keep the links at the period it runs
at. A point-mass scenario's period is the user's to choose (an explicit failure says so). For
other models, whose plant is stiffer in some configurations, the design may shorten the period
by a whole factor that keeps it a whole number of physics steps, and reports it.
"""

from __future__ import annotations

from typing import Any, Callable

FACTORS = (2, 4, 5, 10)  # the period is divided by these, shortest last


def shorter_periods(period: float, timestep: float) -> list[float]:
    """period / k for k in FACTORS that stay a whole number (>= 1) of physics steps."""
    out = []
    for k in FACTORS:
        h = period / k
        steps = h / timestep
        if steps >= 1.0 - 1e-9 and abs(steps - round(steps)) <= 1e-6 * steps:
            out.append(h)
    return out


def shorter_period_design(scenario: Any, period: float,
                          design_at: Callable[[Any, float], Any]) -> Any | None:
    """The first design validated at a shorter period (``design_at(scenario_at_h, h)``), with
    ``search['period_shortened_from']`` = the scenario's period; None if none is."""
    for h in shorter_periods(period, scenario.timestep):
        design = design_at(scenario.with_period(h), h)
        if design.feasible and design.validation and design.validation.get('links_kept'):
            return design.replace(search=dict(design.search or {},
                                              period_shortened_from=period))
    return None
