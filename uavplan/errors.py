"""Exception tree of uavplan: every error a user can cause is one of these, with a message that names the fix.

UavplanError
├── ParameterError      a setting or model parameter outside its declared range (also a ValueError)
├── MissionError        a mission that cannot be posed (start or goal inside an obstacle, t_max too short, ...)
├── PlanningError       planning ran but did not give a usable plan
│   └── InfeasibleError no candidate met every constraint
└── ClusterError        the planning cluster cannot be used (malformed address, unreachable, incompatible)
"""

from __future__ import annotations


class UavplanError(Exception):
    """Root of every error uavplan raises on purpose."""


class ParameterError(UavplanError, ValueError):
    """A parameter is outside its declared range or has the wrong type."""


class MissionError(UavplanError, ValueError):
    """The mission as given cannot be flown (geometry, limits or budgets contradict each other)."""


class PlanningError(UavplanError):
    """Planning ran but did not produce a usable plan."""


class InfeasibleError(PlanningError):
    """No candidate trajectory satisfied every constraint."""


class ClusterError(UavplanError):
    """The planning cluster cannot be used: a malformed address, no scheduler, no workers, or workers that
    cannot run this version of uavplan."""
