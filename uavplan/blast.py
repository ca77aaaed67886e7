"""BLAST-Lite (NREL, PyPI ``blast-lite`` 1.1.1) as an optional battery model: a pack's capacity from a fitted
commercial-cell lifetime model, advanced segment by segment, its state kept per pack.

BLAST-Lite's models are state equations (Gasper et al., NREL): each model keeps states such as calendar and
cycling capacity losses and advances them over a segment of a time / state-of-charge / temperature history from
the segment's stressors (duration, equivalent full cycles, depth of discharge, mean SoC, anode potential, C-rate,
temperature). Their losses are *not* additive across segments (a power law in time advanced as a state), so a
pack's figure is the state carried from segment to segment, never a sum of per-mission figures: see
:class:`BlastPack`. It costs about a millisecond per segment (1,000 x uavplan's closed form), so the swarm never
calls it; the ledger and :meth:`uavplan.aging.PhysicalAging.assess` may.

No network and no file output: BLAST-Lite's climate-data helpers (NSRDB over HSDS) are never called. BLAST-Lite
1.1.1 declares ``numpy<2`` and calls ``numpy.trapz``, which NumPy 2.4 removed; uavplan installs it without its
declared dependencies (``pip install --no-deps blast-lite==1.1.1 h5pyd geopy``: the modules its package
``__init__`` imports) and, when it loads BLAST-Lite, adds ``numpy.trapz`` as the alias of ``numpy.trapezoid``
(the same trapezoidal rule, renamed in NumPy 2.0) if it is missing.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .errors import MissionError

GRAPHITE_NMC_NCA = ("Nmc111_Gr_Kokam75Ah_Battery", "Nmc111_Gr_Sanyo2Ah_Battery", "Nmc622_Gr_DENSO50Ah_Battery",
                    "Nmc811_GrSi_LGMJ1_4Ah_Battery", "Nmc811_GrSi_LGM50_5Ah_Battery", "NMC_Gr_50Ah_B1",
                    "NMC_Gr_50Ah_B2", "NMC_Gr_75Ah_A", "Nca_Gr_Panasonic3Ah_Battery",
                    "NCA_GrSi_SonyMurata2p5Ah_Battery")
"""BLAST-Lite 1.1.1's models of NMC and NCA cells with graphite (or graphite-silicon) anodes: the chemistry
family of drone packs (LiPo packs are LCO/NMC on graphite). Left out: its two LFP models, the LMO second-life
model and the NMC/LTO model (a titanate anode)."""
PREFIX = "blast:"
"""A battery model named ``blast:<BLAST-Lite class>`` (e.g. ``blast:Nmc111_Gr_Sanyo2Ah_Battery``)."""


def _models() -> Any:
    """BLAST-Lite's ``blast.models``, with NumPy's ``trapz`` alias restored where NumPy 2.4+ removed it."""
    if not hasattr(np, "trapz"):
        setattr(np, "trapz", np.trapezoid)  # noqa: B010  # same rule, renamed in NumPy 2.0
    try:
        return importlib.import_module("blast.models")
    except ImportError as exc:
        raise MissionError(f"battery model BLAST-Lite is not installed ({exc}); install it with 'pip install "
                           f"--no-deps blast-lite==1.1.1 h5pyd geopy'") from None


def available() -> bool:
    """Whether BLAST-Lite can be loaded here."""
    try:
        _models()
    except MissionError:
        return False
    return True


def model_class(name: str) -> Any:
    """The BLAST-Lite model class called ``name`` (with or without the ``blast:`` prefix)."""
    name = name.removeprefix(PREFIX)
    models = _models()
    known = sorted(models.available_models())
    if name not in known:
        raise MissionError(f"battery model 'blast:{name}': BLAST-Lite has no such model (known: {', '.join(known)})")
    return getattr(models, name)


_KEPT = ("states", "outputs")
_STRESSORS = ("t_days", "efc")


@dataclass
class BlastPack:
    """One pack's BLAST-Lite model and its state. ``state()`` is what the ledger stores per pack (JSON); a pack
    rebuilt with :meth:`from_state` continues exactly where it stopped, because every BLAST-Lite model advances
    from the last value of each state, output and cumulative stressor (time, equivalent full cycles) only."""

    model: str
    cell: Any

    @classmethod
    def new(cls, model: str) -> BlastPack:
        name = model.removeprefix(PREFIX)
        return cls(name, model_class(name)())

    @classmethod
    def from_state(cls, state: Mapping[str, Any]) -> BlastPack:
        """From :meth:`state`'s dictionary."""
        pack = cls.new(str(state["model"]))
        for part in _KEPT:
            for k, v in state[part].items():
                getattr(pack.cell, part)[k] = np.array([float(v)])
        for k in _STRESSORS:
            pack.cell.stressors[k] = np.array([float(state["stressors"][k])])
        return pack

    def state(self) -> dict[str, Any]:
        """The model name and the last value of each state, output and cumulative stressor (JSON-safe)."""
        return {"model": self.model, **{part: {k: float(np.asarray(v)[-1]) for k, v in getattr(self.cell, part).items()}
                                        for part in _KEPT},
                "stressors": {k: float(np.asarray(self.cell.stressors[k])[-1]) for k in _STRESSORS}}

    @property
    def capacity(self) -> float:
        """Relative discharge capacity q (1 = new)."""
        return float(np.asarray(self.cell.outputs["q"])[-1])

    @property
    def fade(self) -> float:
        """Capacity fade 1 - q."""
        return 1.0 - self.capacity

    def advance(self, t_s: ArrayLike, soc: ArrayLike, temperature_c: ArrayLike | float) -> BlastPack:
        """Advance the state over one segment: times t_s (n,) s increasing, state of charge soc (n,) in [0, 1],
        cell temperature degC (scalar or (n,)). One BLAST-Lite state update (its own stressor extraction)."""
        t = np.asarray(t_s, float)
        s = np.clip(np.asarray(soc, float), 0.0, 1.0)
        temp = np.broadcast_to(np.asarray(temperature_c, float), t.shape).copy()
        if t.ndim != 1 or t.size < 2 or s.shape != t.shape or np.any(np.diff(t) <= 0):
            raise MissionError(f"BLAST-Lite segment needs increasing times (n,) and SoC (n,), n >= 2; got "
                               f"{t.shape} and {s.shape}")
        self.cell.update_battery_state(t - t[0], s, temp)
        return self

    def simulate(self, t_s: ArrayLike, soc: ArrayLike, temperature_c: ArrayLike | float, years: float) -> BlastPack:
        """BLAST-Lite's own life simulation: the profile (one period) repeated until ``years``, broken into
        segments at every equivalent full cycle or day (``simulate_battery_life``)."""
        t = np.asarray(t_s, float)
        temp = np.broadcast_to(np.asarray(temperature_c, float), t.shape).copy()
        self.cell.simulate_battery_life({"Time_s": t - t[0], "SOC": np.asarray(soc, float), "Temperature_C": temp},
                                        threshold_time=years)
        return self

    def fade_at(self, days: ArrayLike) -> np.ndarray:
        """Capacity fade at ``days`` (interpolated on the simulated history)."""
        return np.asarray(1.0 - np.interp(np.asarray(days, float), np.asarray(self.cell.stressors["t_days"], float),
                                          np.asarray(self.cell.outputs["q"], float)))
