"""How finely trajectories are checked: one resolution for every dense check (as OMPL's SpaceInformation sets
the state-validity checking resolution once for every planner and validator).

The certificate (:func:`uavplan.certificate.certify`), its pluggable state checks (exact clearance, geofence) and the
fleet's separation certificate all take their samples from one :class:`Resolution`, so a check cannot quietly be
coarser than another. Output sampling (setpoint rates, archive messages) is not a check and is not set here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ._validation import Interval, check_params

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Resolution:
    """The sampling of every dense check.

    Parameters
    ----------
    dt_s : float, default 1e-3
        Largest time step of the certificate's grid, s (speed, rotor torques, boundary states are checked there).
    max_spacing_m : float, default 0.05
        Largest distance between consecutive samples of a check of position, m; the grid is refined until it holds.
    radius_fraction : float, default 0.25
        Clearance is checked at samples no further apart than this fraction of the vehicle's safety radius (and
        ``max_spacing_m``): between two samples the sphere's centre stays within an eighth of the radius of one.
    """

    dt_s: float = 1e-3
    max_spacing_m: float = 0.05
    radius_fraction: float = 0.25

    _constraints: ClassVar[dict[str, Interval]] = {
        "dt_s": Interval(float, 0.0, 0.1, closed="right"),
        "max_spacing_m": Interval(float, 0.0, 1.0, closed="right"),
        "radius_fraction": Interval(float, 0.0, 1.0, closed="right"),
    }

    def __post_init__(self) -> None:
        check_params("Resolution", {k: getattr(self, k) for k in self._constraints}, self._constraints)

    def clearance_step_m(self, safety_radius_m: float) -> float:
        """Largest spacing (m) of the samples at which a vehicle of this safety radius is checked for clearance."""
        return min(self.max_spacing_m, self.radius_fraction * safety_radius_m) if safety_radius_m > 0 \
            else self.max_spacing_m

    def separation_dt_s(self, smallest_radius_m: float, fastest_mps: float) -> float:
        """Time step (s) of the fleet's separation check: two vehicles at ``fastest_mps`` close in by at most a
        ``radius_fraction`` of the smallest safety radius between samples (never below 1 ms)."""
        return max(self.radius_fraction * smallest_radius_m / max(2.0 * fastest_mps, 1e-6), 1e-3)

    def thin(self, points: Array, step_m: float) -> NDArray[np.intp]:
        """Indices of a subset of consecutive positions (N, 3), first and last included, in which each kept
        sample is at most ``step_m`` (along the polyline) after the previous one: a check that needs ``step_m``
        spacing may read only these. The input must already be that fine."""
        n = points.shape[0]
        if n <= 2:
            return np.arange(n)
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
        from . import kernels  # numba loads with the first certificate, not with this module

        if kernels.AVAILABLE:
            return kernels.thin_arc(arc, float(step_m))  # type: ignore[no-any-return]
        return thin_arc(arc, step_m)


def thin_arc(arc: NDArray[np.float64], step_m: float) -> NDArray[np.intp]:
    """:meth:`Resolution.thin` on the cumulative arc length (N,) m (the reference of the compiled kernel)."""
    n = arc.size
    keep = [0]
    while keep[-1] < n - 1:
        nxt = int(np.searchsorted(arc, arc[keep[-1]] + step_m, side="right")) - 1
        keep.append(max(nxt, keep[-1] + 1))  # a gap wider than step_m is kept as it is
    return np.asarray(keep, dtype=np.intp)
