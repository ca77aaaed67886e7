"""A quick run of ``python -m tools.bench latency``: every plan arrives on both loopback paths, and the figures
it prints are times of a plausible order (below the 5 s at which it gives up)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.e2e  # plans missions end to end (deselect with -m 'not e2e')

ROOT = Path(__file__).resolve().parents[2]


def test_latency_benchmark_delivers_every_plan_on_both_paths():
    proc = subprocess.run([sys.executable, "-m", "tools.bench", "latency", "--plans", "10"], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    rows = re.findall(r"(\w+): plan of ([\d,]+) bytes, publish-to-receive median ([\d.]+) ms, p90 ([\d.]+) ms "
                      r"over (\d+) plans", proc.stdout)
    assert [r[0] for r in rows] == ["peer", "rendezvous"]
    for _, size, median, p90, n in rows:
        assert int(n) == 10 and int(size.replace(",", "")) > 20_000
        assert 0 < float(median) <= float(p90) < 5000
