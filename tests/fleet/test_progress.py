"""A batch job's progress lines: one per phase with its time, at most one every 10 s with counts and time left."""

from __future__ import annotations

from uavplan.fleet.progress import ProgressLog, phase_event


class Sink:
    """A text stream that keeps what is written (the repository's own io package shadows the standard one)."""

    def __init__(self) -> None:
        self.text = ""

    def write(self, s: str) -> int:
        self.text += s
        return len(s)

    def flush(self) -> None:
        pass

    def getvalue(self) -> str:
        return self.text


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_lines_per_phase_and_rate_limited_counts_with_the_time_left() -> None:
    out, clock = Sink(), Clock()
    log = ProgressLog("riverside", out, every_s=10.0, quiet_s=0.0, clock=clock)
    log(*phase_event("planning", 4))
    for k in range(4):  # a vehicle every 6 s: lines at 12 s and 24 s only
        clock.t += 6.0
        log(f"uav{k}", "planned")
    clock.t += 1.0
    log(*phase_event("outputs", 0))
    clock.t += 3.0
    log.close()
    assert out.getvalue().splitlines() == [
        "uavplan-fleet: riverside: planning 4 vehicles",
        "uavplan-fleet: riverside: planning 2/4 vehicles, 0:12 elapsed, about 0:12 left",
        "uavplan-fleet: riverside: planning 4/4 vehicles, 0:24 elapsed",
        "uavplan-fleet: riverside: planning done in 0:25",
        "uavplan-fleet: riverside: outputs",
        "uavplan-fleet: riverside: outputs done in 0:03",
    ]


def test_a_vehicle_counted_once_however_many_events_it_has() -> None:
    out, clock = Sink(), Clock()
    log = ProgressLog("s", out, every_s=0.0, quiet_s=0.0, clock=clock)
    log(*phase_event("deconfliction round 1", 2))
    for event in ("planned", "certified", "failed: too close"):
        clock.t += 1.0
        log("uav1", event)
    last = out.getvalue().splitlines()[-1]
    assert last == "uavplan-fleet: s: deconfliction round 1 1/2 vehicles, 0:03 elapsed, about 0:03 left"


def test_a_short_run_says_nothing_and_a_long_one_everything() -> None:
    """Within the quiet start nothing is printed (a short run's result or error line stands alone); a run that
    goes on prints what it held back once it passes the quiet start."""
    out, clock = Sink(), Clock()
    short = ProgressLog("s", out, quiet_s=10.0, clock=clock)
    short(*phase_event("planning", 1))
    clock.t += 3.0
    short("uav1", "planned")
    short.close()
    assert out.getvalue() == ""
    out, clock = Sink(), Clock()
    long = ProgressLog("s", out, every_s=5.0, quiet_s=10.0, clock=clock)
    long(*phase_event("planning", 3))
    clock.t += 4.0
    long("uav1", "planned")
    clock.t += 8.0
    long("uav2", "planned")
    lines = out.getvalue().splitlines()
    assert lines == ["uavplan-fleet: s: planning 3 vehicles",
                     "uavplan-fleet: s: planning 2/3 vehicles, 0:12 elapsed, about 0:06 left"]
