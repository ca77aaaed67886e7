"""Assignment by wear against a brute-force optimum on small cases."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from uavplan.aging import assign_by_wear
from uavplan.errors import MissionError


@pytest.mark.parametrize("seed", range(8))
def test_assignment_is_the_brute_force_bottleneck_optimum(seed):
    rng = np.random.default_rng(seed)
    m, u = int(rng.integers(2, 5)), 5
    now = rng.uniform(0, 0.3, u)  # each unit's loss so far
    inc = rng.uniform(0.0, 0.1, (m, 1)) * rng.uniform(0.5, 1.5, (1, u))  # what each mission adds to each unit
    loss = now[None, :] + inc
    if seed % 2:  # ties: equal units, so the bottleneck has several optima and the sum decides
        loss = np.round(loss, 2)
    got = assign_by_wear(loss)
    assert len(set(got.tolist())) == m
    best = min((max(loss[i, p[i]] for i in range(m)), sum(loss[i, p[i]] for i in range(m)))
               for p in itertools.permutations(range(u), m))
    mine = (max(loss[i, got[i]] for i in range(m)), sum(loss[i, got[i]] for i in range(m)))
    assert mine[0] == best[0]  # the largest loss after the day: the exact optimum
    assert mine[1] == pytest.approx(best[1], rel=1e-12)  # then the least total among those


def test_the_most_worn_unit_gets_the_lightest_mission():
    loss = np.array([0.5, 0.1, 0.0])[None, :] + np.array([[0.2], [0.01]])  # a heavy and a light mission
    # heavy on the new unit (0.2), light on the lightly worn one (0.11); the worn one (0.5) stays on the ground
    assert assign_by_wear(loss).tolist() == [2, 1]
    with pytest.raises(MissionError, match="missions <= units"):
        assign_by_wear(np.zeros((3, 2)))
