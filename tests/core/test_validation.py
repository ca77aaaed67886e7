"""Inputs that used to slip through the core's checks now raise clear errors."""

from __future__ import annotations

import pytest

from uavplan import Box, MaxEvaluations, MaxIterations, ParameterError, Weighting, World


def test_box_with_nan_yaw_is_rejected():
    with pytest.raises(ParameterError, match=r"obstacle 'b': yaw_rad must be finite, got nan"):
        Box("b", (0.0, 0.0, 0.0), (1.0, 1.0, 1.0), float("nan"))


@pytest.mark.parametrize(("cls", "value"), [(MaxIterations, -5), (MaxEvaluations, 0)])
def test_negative_budgets_are_rejected(cls, value):
    with pytest.raises(ParameterError, match=rf"The 'n' parameter of {cls.__name__} must be an int"):
        cls(value)


def test_preference_whose_sum_overflows_is_rejected():
    with pytest.raises(ParameterError, match="positive sum"):
        Weighting((1e308,) * 5)  # the sum is inf: normalising it would give an all-zero preference


def test_world_with_nan_bounds_is_rejected():
    with pytest.raises(ParameterError, match="bounds_min_m must be below bounds_max_m"):
        World.of([], (float("nan"), 0.0, 0.0), (1.0, 1.0, 1.0))
