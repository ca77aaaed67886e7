"""The space-time broad phase of the separation certificate against the exact check of every pair."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavplan.fleet.separation import box_pairs, sampled_pairs, separation
from uavplan.fleet.site import FLEET_RESOLUTION


def _all_overlaps(lo, hi):
    n = lo.shape[0]
    return {(i, j) for i in range(n) for j in range(i + 1, n)
            if np.all(lo[i] <= hi[j]) and np.all(lo[j] <= hi[i])}


@pytest.mark.parametrize("seed", range(4))
def test_box_pairs_are_every_overlapping_pair(seed):
    """Boxes of mixed sizes (2 % of them ten times larger, tested against all) against the O(n^2) overlap test."""
    rng = np.random.default_rng(seed)
    n = 400
    lo = rng.uniform(-30, 30, (n, 3))
    size = rng.uniform(0.1, 3.0, (n, 3))
    size[rng.random(n) < 0.02] *= 10.0
    i, j = box_pairs(lo, lo + size)
    got = list(zip(i.tolist(), j.tolist(), strict=True))
    assert len(got) == len(set(got))  # each pair once
    assert set(got) == _all_overlaps(lo, lo + size)


def _walks(rng, n, steps, span):
    """Random walks (n, steps, 3) in a box of ``span`` m, 0.3 m per step at most per axis."""
    p0 = rng.uniform(0, span, (n, 1, 3))
    return p0 + np.cumsum(rng.uniform(-0.3, 0.3, (n, steps, 3)), axis=1)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("chunk", [7, 50, 1000])
def test_sampled_pairs_equal_the_exact_pairwise_check(seed, chunk):
    """Every pair within its separation + pad, its exact smallest margin and sample, whatever the chunking."""
    rng = np.random.default_rng(seed)
    n, steps, pad = 60, 90, 1.0
    pos = _walks(rng, n, steps, 25.0)
    half = rng.uniform(0.3, 0.8, n)
    found = sampled_pairs((pos[:, c:c + chunk] for c in range(0, steps, chunk)), half, pad_m=pad, window=5)
    got = {(int(a), int(b)): (float(m), int(k))
           for a, b, m, k in zip(found.i, found.j, found.margin_m, found.sample, strict=True)}
    want = {}
    for a in range(n):
        for b in range(a + 1, n):
            d = np.sqrt(((pos[a] - pos[b]) ** 2).sum(axis=1)) - half[a] - half[b]
            if d.min() <= pad:
                want[(a, b)] = (float(d.min()), int(np.argmin(d)))
    assert any(m < 0 for m, _ in want.values())  # the fleets do conflict
    assert got.keys() == want.keys()
    for key, (m, k) in want.items():
        assert got[key][0] == pytest.approx(m, abs=1e-12) and got[key][1] == k


class Line:
    """Constant velocity from p0 to p1 over [0, t_f] s, hovering at p1 after (a Trajectory's interface)."""

    def __init__(self, p0, p1, t_f):
        self.p0, self.p1, self.t_f = np.asarray(p0, float), np.asarray(p1, float), float(t_f)

    def positions(self, t):
        u = np.clip(np.asarray(t, float) / self.t_f, 0.0, 1.0)[:, None]
        return self.p0 + u * (self.p1 - self.p0)

    def derivatives(self, t):
        t = np.asarray(t, float)
        v = np.where((t <= self.t_f)[:, None], (self.p1 - self.p0) / self.t_f, 0.0)
        return np.stack([self.positions(t), v])


def _exact_pairwise(plans, margin, ts):
    pos = np.stack([tr.positions(ts) for _, tr, _ in plans])
    best, pair, conflicts = math.inf, None, []
    for a in range(len(plans)):
        for b in range(a + 1, len(plans)):
            m = float(np.min(np.linalg.norm(pos[a] - pos[b], axis=-1))) - plans[a][2] - plans[b][2] - margin
            if m < best:
                best, pair = m, (plans[a][0], plans[b][0])
            if m < 0:
                conflicts.append((a, b, m))
    return best, pair, conflicts


@pytest.mark.parametrize("seed", range(3))
def test_separation_equals_the_exact_pairwise_check_on_random_fleets(seed):
    rng = np.random.default_rng(seed)
    n = 80
    plans = [(f"v{k}", Line(rng.uniform(-12, 12, 3), rng.uniform(-12, 12, 3), rng.uniform(10, 30)), 0.3)
             for k in range(n)]
    rep = separation(plans, 0.5, FLEET_RESOLUTION)
    # the certificate's grid, from its documented rule: dt from the smallest radius and the fastest vehicle
    vmax = max(float(np.linalg.norm(t.p1 - t.p0)) / t.t_f for _, t, _ in plans)
    horizon = max(t.t_f for _, t, _ in plans)
    dt = FLEET_RESOLUTION.separation_dt_s(0.3, vmax)
    ts = np.linspace(0.0, horizon, int(math.ceil(horizon / dt)) + 1)
    best, pair, conflicts = _exact_pairwise(plans, 0.5, ts)
    assert conflicts  # crossing lines at random: some pairs conflict
    assert [(c.i, c.j) for c in rep.conflicts] == [(a, b) for a, b, _ in conflicts]
    np.testing.assert_allclose([c.shortfall_m for c in rep.conflicts], [m for _, _, m in conflicts], atol=1e-9)
    assert rep.closest == pair and rep.min_margin_m == pytest.approx(best, abs=1e-9)


def test_far_apart_fleet_reports_its_exact_minimum():
    """No pair within the pad: the pad grows until the closest pair is found, its margin exact."""
    plans = [("a", Line((0, 0, 5), (10, 0, 5), 10.0), 0.3), ("b", Line((0, 50, 5), (10, 50, 5), 10.0), 0.3),
             ("c", Line((0, 130, 5), (10, 130, 5), 10.0), 0.3)]
    rep = separation(plans, 0.5, FLEET_RESOLUTION)
    assert rep.conflicts == () and rep.closest == ("a", "b")
    assert rep.min_margin_m == pytest.approx(50.0 - 1.1, abs=1e-9)


# ---- as flown: every relative time shift within the timing windows ------------------------------------------------

class _Line:
    """A straight flight from a to b over [0, t_f] at constant speed, held at its ends outside (a Motion)."""

    def __init__(self, a, b, t_f: float) -> None:
        self.a, self.b, self.t_f = np.asarray(a, float), np.asarray(b, float), float(t_f)

    def positions(self, t_s):
        u = np.clip(np.asarray(t_s, float) / self.t_f, 0.0, 1.0)[..., None]
        return self.a + u * (self.b - self.a)

    def derivatives(self, t_s):
        t = np.asarray(t_s, float)
        out = np.zeros((2, t.size, 4))
        out[0, :, :3] = self.positions(t)
        inside = (t > 0) & (t < self.t_f)
        out[1, inside, :3] = (self.b - self.a) / self.t_f
        return out


def _exact_flown(flights, margin_m, resolution, t0_s, t1_s):
    """The definition, pair by pair and shift by shift (the loop the certificate used before its broad phase)."""
    probe = np.linspace(t0_s, t1_s, 800)
    fastest = max(float(np.max(np.linalg.norm(f.motion.derivatives(probe)[1, :, :3], axis=-1))) for f in flights)
    dt = resolution.separation_dt_s(min(f.radius_m for f in flights), fastest)
    pad = int(math.ceil(2 * max(f.window_s for f in flights) / dt))
    n = int(math.ceil((t1_s - t0_s) / dt)) + 1
    pos = np.stack([f.motion.positions(t0_s + dt * np.arange(-pad, n + pad)) for f in flights])
    best, pair, conflicts = math.inf, None, []
    for i in range(len(flights)):
        for j in range(i + 1, len(flights)):
            a, b = flights[i], flights[j]
            need = a.radius_m + b.radius_m + margin_m + a.allowance_m + b.allowance_m
            k_max = int(math.ceil((a.window_s + b.window_s) / dt))
            d_min = min(float(np.linalg.norm(pos[i, pad:pad + n] - pos[j, pad + k:pad + k + n], axis=-1).min())
                        for k in range(-k_max, k_max + 1))
            if d_min - need < best:
                best, pair = d_min - need, (a.id, b.id)
            if d_min - need < 0:
                conflicts.append((i, j, d_min - need))
    return best, pair, conflicts


@pytest.mark.parametrize(("seed", "compiled"), [(0, True), (1, True), (2, True), (3, True), (0, False), (1, False)])
def test_flown_separation_equals_the_exact_loop_over_every_shift(seed, compiled, monkeypatch):
    """Crossing and head-on straight flights, some with timing windows (mission files) and some without
    (setpoint streams): the same smallest margin, closest pair and conflicts, bit for bit (with the compiled
    fine phase and with its array form)."""
    from uavplan import kernels
    from uavplan.fleet.separation import Flight, flown_separation

    if not compiled:
        monkeypatch.setattr(kernels, "AVAILABLE", False)

    rng = np.random.default_rng(seed)
    flights = []
    for k in range(14):
        a = rng.uniform(-15, 15, 3) * (1, 1, 0.2) + (0, 0, 5)
        b = rng.uniform(-15, 15, 3) * (1, 1, 0.2) + (0, 0, 5)
        t_f = float(np.linalg.norm(b - a) / rng.uniform(1.0, 3.0))
        window = float(rng.choice([0.0, 1.0, 0.4]))
        flights.append(Flight(f"v{k}", _Line(a, b, t_f), float(rng.uniform(0.2, 0.4)),
                              float(rng.uniform(0.0, 0.35)), window))
    horizon = max(f.motion.t_f for f in flights)
    got = flown_separation(flights, 0.5, FLEET_RESOLUTION, t0_s=-2.0, t1_s=horizon)
    best, pair, conflicts = _exact_flown(flights, 0.5, FLEET_RESOLUTION, -2.0, horizon)
    assert got.min_margin_m == best and got.closest == pair
    assert [(c.i, c.j, c.shortfall_m) for c in got.conflicts] == conflicts
    assert conflicts  # crossing routes at these speeds and windows do conflict: the check is exercised


def test_flown_separation_of_a_far_apart_fleet_is_exact():
    """Nobody within the broad phase's pad: it grows until the closest pair shows up, exactly."""
    from uavplan.fleet.separation import Flight, flown_separation

    flights = [Flight(f"v{k}", _Line((40.0 * k, 0, 5), (40.0 * k, 30, 5), 15.0), 0.3, 0.15, 1.0) for k in range(4)]
    got = flown_separation(flights, 0.5, FLEET_RESOLUTION, t0_s=0.0, t1_s=15.0)
    best, pair, _ = _exact_flown(flights, 0.5, FLEET_RESOLUTION, 0.0, 15.0)
    assert got.min_margin_m == best and got.closest == pair and not got.conflicts


@pytest.mark.parametrize("seed", range(3))
def test_flown_separation_kept_up_to_date_equals_a_new_one(seed):
    """Flights changed one at a time (a mission file moved to another layer, or refused for its setpoint stream):
    the kept-up-to-date separation equals a new one on the changed fleet, and the exact loop, after each change."""
    from uavplan.fleet.separation import Flight, FlownSeparation, flown_separation

    rng = np.random.default_rng(seed + 10)

    def line(k: int) -> Flight:
        a = rng.uniform(-12, 12, 3) * (1, 1, 0.2) + (0, 0, 5)
        b = rng.uniform(-12, 12, 3) * (1, 1, 0.2) + (0, 0, 5)
        return Flight(f"v{k}", _Line(a, b, float(np.linalg.norm(b - a) / rng.uniform(1.0, 2.5))), 0.3,
                      float(rng.uniform(0.0, 0.35)), float(rng.choice([0.0, 1.0])))

    flights = [line(k) for k in range(10)]
    horizon = 40.0
    kept = FlownSeparation(flights, 0.5, FLEET_RESOLUTION, t0_s=-1.0, t1_s=horizon)
    before_fastest = kept.grid[0]
    for k in rng.choice(10, 4, replace=False):
        moved = line(int(k))
        flights[int(k)] = Flight(moved.id, moved.motion, 0.3, moved.allowance_m, min(moved.window_s, 1.0))
        before, grid, dt = kept.report(), kept.grid, kept.dt
        probe = kept.margins_with(int(k), flights[int(k)])  # what the update will find, kept nowhere
        assert kept.report() == before
        got = kept.update(int(k), flights[int(k)])
        fresh = flown_separation(flights, 0.5, FLEET_RESOLUTION, t0_s=-1.0, t1_s=horizon)
        best, pair, conflicts = _exact_flown(flights, 0.5, FLEET_RESOLUTION, -1.0, horizon)
        assert got.min_margin_m == fresh.min_margin_m == best and got.closest == fresh.closest == pair
        assert [(c.i, c.j, c.shortfall_m) for c in got.conflicts] == conflicts
        if probe is None:  # the moved flight is faster than any before: the update sampled a new grid
            assert kept._speed(flights[int(k)]) > before_fastest
        else:
            mine = {(j if i == k else i): m for i, j, m in conflicts if k in (i, j)}
            short = {j: m for j, m in probe.items() if m < 0}
            if kept.grid == grid:  # the same grid: the same figures
                assert short == mine
            else:  # the update sampled anew (the fastest flight slowed): within a step of the probe's grid
                assert short.keys() == mine.keys()
                assert all(abs(short[j] - mine[j]) <= 2 * grid[0] * dt
                           for j in mine)
        before_fastest = kept.grid[0]


@pytest.mark.parametrize("seed", range(3))
def test_a_pairs_margin_with_its_allowances_equals_the_exact_loop(seed):
    """One pair measured again with the allowance where each vehicle is (constant here, so the definition's
    loop applies): the compiled shift loop and its reference both equal the loop over every shift."""
    from uavplan.fleet.flights import _pair_margin
    from uavplan.fleet.separation import Flight

    rng = np.random.default_rng(seed + 40)
    for _ in range(6):
        a0, b0 = rng.uniform(-10, 10, 3) * (1, 1, 0.1) + (0, 0, 5), rng.uniform(-10, 10, 3) * (1, 1, 0.1) + (0, 0, 5)
        a1, b1 = rng.uniform(-10, 10, 3) * (1, 1, 0.1) + (0, 0, 5), rng.uniform(-10, 10, 3) * (1, 1, 0.1) + (0, 0, 5)
        fa = Flight("a", _Line(a0, b0, float(rng.uniform(5, 12))), 0.3, float(rng.uniform(0, 0.3)),
                    float(rng.choice([0.0, 0.5, 1.0])))
        fb = Flight("b", _Line(a1, b1, float(rng.uniform(5, 12))), 0.25, float(rng.uniform(0, 0.3)),
                    float(rng.choice([0.4, 1.0])))
        t1 = max(fa.motion.t_f, fb.motion.t_f)
        best, _, _ = _exact_flown([fa, fb], 0.5, FLEET_RESOLUTION, -1.0, t1)
        compiled = _pair_margin(fa, fb, 0.5, FLEET_RESOLUTION, -1.0, t1)
        reference = _pair_margin(fa, fb, 0.5, FLEET_RESOLUTION, -1.0, t1, compiled=False)
        assert compiled == pytest.approx(best, abs=1e-9) and reference == pytest.approx(best, abs=1e-9)
