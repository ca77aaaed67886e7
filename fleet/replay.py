"""``uavplan-fleet replay``: post-flight analysis of an MCAP archive (summary, plots, flight-log tracking,
re-publishing)."""

from __future__ import annotations

import math
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pymap3d

from uavplan.aging import AgingParameters, Damage, Environment, PhysicalAging
from uavplan.airframe import Airframe
from uavplan.frames import Origin, enu_to_ned, yaw_enu_to_ned
from uavplan.io.archive import ArchiveContents, ArchiveWarning, read_archive

from .errors import ReplayError

if TYPE_CHECKING:
    import zenoh

    from .ros2 import Ros2Settings


def _vehicles(contents: ArchiveContents) -> list[str]:
    return sorted({t.split("/")[1] for t in contents.messages if t.endswith("/trajectory")})


def _plan_samples(contents: ArchiveContents, vid: str) -> tuple[np.ndarray, np.ndarray]:
    """(t s, ENU positions (n, 3)) of a vehicle's archived plan (its /<id>/plan samples, else /tf)."""
    if f"/{vid}/plan" in contents.messages:
        s = np.asarray(contents.messages[f"/{vid}/plan"][0][1]["samples"], float)
        return s[:, 0], s[:, 1:4]
    # /tf: the fleet's FrameTransforms per instant (an archive of before holds one FrameTransform a vehicle)
    tf = [(t, f) for t, m in contents.messages.get("/tf", []) for f in m.get("transforms", [m])
          if f["child_frame_id"] == vid]
    t0 = tf[0][0]
    return (np.array([(t - t0) / 1e9 for t, _ in tf]),
            np.array([[f["translation"][k] for k in "xyz"] for _, f in tf]))


@dataclass(frozen=True)
class FlightLog:
    """A flight log's track: times ``t_s`` (s, the log's clock), flown ENU positions (n, 3) in the site frame,
    and, where logged, the yaw (ENU, rad, at ``yaw_t_s``) and the setpoints the vehicle was given (ENU, at
    ``setpoint_t_s``); ``kind`` names the messages read."""

    kind: str
    t_s: np.ndarray
    enu_m: np.ndarray
    yaw_t_s: np.ndarray | None = None
    yaw_rad: np.ndarray | None = None
    setpoint_t_s: np.ndarray | None = None
    setpoint_enu_m: np.ndarray | None = None


MIN_SAMPLES = 5


def read_tlog(flight: Path) -> FlightLog:
    """LOCAL_POSITION_NED of a MAVLink log (NED about the site origin, which the setpoint stream sets)."""
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(str(flight))
    rows = []
    while (m := conn.recv_match(type="LOCAL_POSITION_NED")) is not None:
        rows.append((m.time_boot_ms / 1e3, m.x, m.y, m.z))
    if len(rows) < MIN_SAMPLES:
        raise ReplayError(f"flight log {flight}: found {len(rows)} LOCAL_POSITION_NED messages, need at least "
                          f"{MIN_SAMPLES}")
    f = np.asarray(rows)
    return FlightLog("LOCAL_POSITION_NED", f[:, 0], enu_to_ned(f[:, 1:4]))  # the map is its own inverse


def read_ulog(flight: Path, origin: Origin) -> FlightLog:
    """A PX4 ULog: ``vehicle_local_position`` (NED about its ``ref_lat``/``ref_lon``/``ref_alt``, moved into the
    site frame about ``origin``), ``vehicle_attitude`` (its quaternion's heading) and ``trajectory_setpoint``
    where logged; times from the messages' ``timestamp`` (us since boot)."""
    from pyulog import ULog

    try:
        log = ULog(str(flight), ["vehicle_local_position", "vehicle_attitude", "trajectory_setpoint"])
    except Exception as exc:  # noqa: BLE001 - pyulog raises its own and struct errors on a damaged file
        raise ReplayError(f"flight log {flight}: not a readable ULog ({exc})") from None
    sets = {d.name: d.data for d in log.data_list if d.multi_id == 0}
    lp = sets.get("vehicle_local_position")
    if lp is None or len(lp["timestamp"]) < MIN_SAMPLES:
        n = 0 if lp is None else len(lp["timestamp"])
        raise ReplayError(f"flight log {flight}: found {n} vehicle_local_position messages, need at least "
                          f"{MIN_SAMPLES}")

    def site_enu(ned: np.ndarray) -> np.ndarray:
        if "ref_lat" not in lp or not (np.isfinite(lp["ref_lat"][0]) and np.isfinite(lp["ref_lon"][0])):
            return enu_to_ned(ned)  # no reference: the local frame is taken as the site's
        lat, lon, alt = pymap3d.ned2geodetic(ned[:, 0], ned[:, 1], ned[:, 2], float(lp["ref_lat"][0]),
                                             float(lp["ref_lon"][0]), float(lp["ref_alt"][0]))
        return np.column_stack(pymap3d.geodetic2enu(lat, lon, alt, origin.latitude_deg, origin.longitude_deg,
                                                    origin.altitude_amsl_m))

    out: dict[str, Any] = {}
    if (att := sets.get("vehicle_attitude")) is not None and len(att["timestamp"]):
        w, x, y, z = (np.asarray(att[f"q[{k}]"], float) for k in range(4))
        yaw_ned = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))  # FRD -> NED heading
        out.update(yaw_t_s=att["timestamp"] / 1e6, yaw_rad=yaw_enu_to_ned(yaw_ned))
    if (sp := sets.get("trajectory_setpoint")) is not None and len(sp["timestamp"]):
        p = np.column_stack([np.asarray(sp[f"position[{k}]"], float) for k in range(3)])
        keep = np.all(np.isfinite(p), axis=1)
        if keep.sum() >= MIN_SAMPLES:
            out.update(setpoint_t_s=sp["timestamp"][keep] / 1e6, setpoint_enu_m=site_enu(p[keep]))
    ned = np.column_stack([np.asarray(lp[k], float) for k in "xyz"])
    return FlightLog("vehicle_local_position", lp["timestamp"] / 1e6, site_enu(ned), **out)


def _interp(t: np.ndarray, tp: np.ndarray, values: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(t, tp, values[:, k]) for k in range(values.shape[1])])


def align_setpoints(t_s: np.ndarray, enu_m: np.ndarray, tp: np.ndarray, plan: np.ndarray,
                    resolution_s: float = 0.01) -> tuple[float, float]:
    """The offset (s) that puts logged setpoints on the plan's clock (plan time = log time - offset), fitted by
    least squares over every offset at ``resolution_s`` (coarse on a subsample, then fine around the best), and
    the largest distance (m) of the setpoints from the plan there. Before t = 0 the plan holds its start pose, as
    the setpoint stream's preroll does."""
    def cost(offsets: np.ndarray, idx: np.ndarray) -> np.ndarray:
        tt = t_s[idx][None, :] - offsets[:, None]  # (offsets, samples)
        ref = np.stack([np.interp(tt, tp, plan[:, k]) for k in range(3)], axis=-1)
        return np.mean(np.sum((ref - enu_m[idx][None]) ** 2, axis=-1), axis=1)

    lo, hi = t_s[0] - tp[-1], t_s[-1] - tp[0]
    coarse = np.arange(lo, hi + 0.1, 0.1)
    sub = np.linspace(0, len(t_s) - 1, min(len(t_s), 400)).astype(int)
    best = coarse[np.argmin(cost(coarse, sub))]
    fine = np.arange(best - 0.2, best + 0.2 + resolution_s / 2, resolution_s)
    offset = float(fine[np.argmin(cost(fine, np.arange(len(t_s))))])
    dev = np.linalg.norm(_interp(t_s - offset, tp, plan) - enu_m, axis=1)
    return offset, float(dev.max())


def flight_report(contents: ArchiveContents, vid: str, flight: Path) -> dict[str, Any]:
    """Compare a flight log with the archived plan: tracking error (flown against planned position at the same
    plan time), the flown figures, and with a ULog the yaw error and how far the logged setpoints stray from
    the plan. A .tlog's LOCAL_POSITION_NED has t = 0 at its first sample = the plan's t = 0; a ULog is put on
    the plan's clock by its trajectory_setpoint (:func:`align_setpoints`), else by the same first-sample rule."""
    if not flight.exists() or flight.suffix not in (".tlog", ".ulg"):
        raise ReplayError(f"flight log {flight}: must be an existing .tlog (MAVLink) or .ulg (PX4 ULog) file")
    tp, plan = _plan_samples(contents, vid)
    extra: dict[str, Any] = {}
    if flight.suffix == ".ulg":
        log = read_ulog(flight, _origin(contents, vid))
    else:
        log = read_tlog(flight)
    if log.setpoint_t_s is not None and log.setpoint_enu_m is not None:
        offset, sp_dev = align_setpoints(log.setpoint_t_s, log.setpoint_enu_m, tp, plan)
        extra.update(alignment="trajectory_setpoint", clock_offset_s=offset, setpoint_deviation_max_m=sp_dev)
    else:
        offset = float(log.t_s[0])
        extra.update(alignment="first sample", clock_offset_s=offset)
    t = log.t_s - offset
    inside = (t >= 0.0) & (t <= tp[-1] + 1e-9)  # the flight itself, on the plan's clock
    if inside.sum() < MIN_SAMPLES:
        raise ReplayError(f"flight log {flight}: {int(inside.sum())} {log.kind} samples within the plan's "
                          f"0 .. {tp[-1]:.1f} s, need at least {MIN_SAMPLES}")
    t, flown = t[inside], log.enu_m[inside]
    err = np.linalg.norm(flown - _interp(t, tp, plan), axis=1)
    if log.yaw_t_s is not None and log.yaw_rad is not None:
        ty = log.yaw_t_s - offset
        keep = (ty >= 0.0) & (ty <= tp[-1] + 1e-9)
        if keep.any():
            yaw_plan = np.interp(ty[keep], tp, np.unwrap(_plan_yaw(contents, vid)))
            dy = np.angle(np.exp(1j * (log.yaw_rad[keep] - yaw_plan)))
            extra.update(yaw_error_max_deg=float(np.degrees(np.abs(dy).max())),
                         yaw_error_max_at_s=float(ty[keep][np.argmax(np.abs(dy))]))
    flown_aging = flown_assessment(contents, vid, t, flown)
    return {
        "vehicle": vid, "log": log.kind, "samples": len(t), "duration_s": float(t[-1] - t[0]),
        "tracking_error_mean_m": float(err.mean()), "tracking_error_rms_m": float(np.sqrt(np.mean(err**2))),
        "tracking_error_max_m": float(err.max()), "tracking_error_max_at_s": float(t[np.argmax(err)]),
        "flown_length_m": float(np.sum(np.linalg.norm(np.diff(flown, axis=0), axis=1))),
        "flown_energy_estimate_j": flown_aging["shaft_energy_j"],
        "flown_aging": flown_aging["assessment"], **extra,
    }


def _origin(contents: ArchiveContents, vid: str) -> Origin:
    """The site origin the archived plan of ``vid`` is about."""
    o = contents.messages[f"/{vid}/plan"][0][1]["origin"]
    return Origin(o["latitude_deg"], o["longitude_deg"], o["altitude_amsl_m"])


def _plan_yaw(contents: ArchiveContents, vid: str) -> np.ndarray:
    return np.asarray(contents.messages[f"/{vid}/plan"][0][1]["samples"], float)[:, 4]


def _aging_message(contents: ArchiveContents, vid: str) -> dict[str, Any]:
    msgs = contents.messages.get(f"/{vid}/aging")
    if not msgs:
        raise ReplayError(f"archive: no /{vid}/aging channel (written by uavplan before aging was recorded): "
                          f"cannot assess or record its aging")
    return dict(msgs[-1][1])


def aging_model(contents: ArchiveContents, vid: str) -> tuple[PhysicalAging, Airframe]:
    """(PhysicalAging, Airframe) the plan of ``vid`` was scored with, from its /<vid>/aging message."""
    msg = _aging_message(contents, vid)
    model = msg["model"]
    aging = PhysicalAging(parameters=AgingParameters(**model["parameters"]),
                          environment=Environment(**model["environment"]), wear=Damage.from_dict(model["wear"]))
    return aging, Airframe(**msg["airframe_parameters"])


def flown_assessment(contents: ArchiveContents, vid: str, t: np.ndarray, flown_enu: np.ndarray,
                     window_s: float = 1.0) -> dict[str, Any]:
    """Aging and shaft energy of a flown track: positions smoothed and differentiated up to snap by a
    Savitzky-Golay filter (order 5, ``window_s``), yaw from the plan, then flatness gives the rotor thrusts and
    the aging model the exact figures, as for a plan. Thrusts are estimates: log noise adds small stress
    cycles, so the flown arm damage is an upper estimate."""
    from scipy.signal import savgol_filter

    from uavplan.flatness import FlatOutputs, vehicle_state

    aging, airframe = aging_model(contents, vid)
    dt = float(np.median(np.diff(t)))
    if np.any(np.abs(np.diff(t) - dt) > 0.25 * dt):  # resample an irregular log onto its median rate
        tt = np.arange(t[0], t[-1] + 1e-9, dt)
        flown_enu = np.column_stack([np.interp(tt, t, flown_enu[:, k]) for k in range(3)])
        t = tt
    win = max(7, int(round(window_s / dt)) | 1)
    if win > len(t):
        win = len(t) if len(t) % 2 else len(t) - 1
    if win < 7:
        raise ReplayError(f"flight log: {len(t)} samples are too few to differentiate up to snap (need 7)")
    d = [savgol_filter(flown_enu, win, 5, deriv=k, delta=dt, axis=0, mode="interp") for k in range(5)]
    tp, _ = _plan_samples(contents, vid)
    samples = np.asarray(contents.messages[f"/{vid}/plan"][0][1]["samples"], float) \
        if f"/{vid}/plan" in contents.messages else None
    yaw = np.interp(t, tp, np.unwrap(samples[:, 4])) if samples is not None else np.zeros_like(t)
    yd = [savgol_filter(yaw, win, 5, deriv=k, delta=dt, mode="interp") for k in range(4)]
    flat = FlatOutputs(pos=d[0], vel=d[1], acc=d[2], jerk=d[3], snap=d[4], yaw=yd[0], yaw_rate=yd[1],
                       yaw_acc=yd[2], yaw_jerk=yd[3])
    st = vehicle_state(flat, airframe)
    power = st.rotor_power_w.sum(axis=-1)
    return {"assessment": aging.assess(st.rotor_thrusts_n.T, t - t[0], airframe).to_dict(),
            "shaft_energy_j": float(np.trapezoid(power, t))}


def _worst(damage: dict[str, float]) -> str:
    k, v = Damage.from_dict(damage).worst
    return f"{k} {v:.3e}"


def _commit(contents: ArchiveContents, path: Path, vehicles: list[str], state: str,
            flown: dict[str, Any] | None) -> None:
    from .ledger import Ledger, Record, state_dir

    meta = contents.metadata.get("uavplan", {})
    summ = contents.messages.get("/fleet/summary")
    if not contents.complete or not summ or not meta.get("run_id"):
        raise ReplayError(f"archive {path}: {'unfinished' if not contents.complete else 'has no run id'}: "
                          f"nothing recorded")
    site = summ[-1][1]["site"]
    records = []
    for vid in ([flown["vehicle"]] if flown is not None else vehicles):
        msg = _aging_message(contents, vid)
        assessment = flown["flown_aging"] if flown is not None else msg["increment"]
        if assessment is None:
            raise ReplayError(f"archive {path}: vehicle {vid!r} has no certified plan: nothing recorded")
        records.append(Record.from_assessment(
            assessment, run_id=meta["run_id"], serial=msg["serial"], airframe=msg["airframe"],
            source="flight" if flown is not None else "plan", site=site, vehicle=vid,
            mission_hash=meta.get("content_hash", "")))
    with Ledger(state_dir(state or None)) as ledger:
        after = ledger.commit(records)
    what = "flown trajectory" if flown is not None else "planned trajectories"
    print(f"recorded run {meta['run_id']} ({what}) in {ledger.path}: " + ", ".join(
        f"{k} worst {_worst(v.damage.to_dict())}" for k, v in after.items()))


def plots(contents: ArchiveContents, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    written = []
    fig, ax = plt.subplots(figsize=(7, 7))
    scene = contents.messages.get("/scene", [])
    if scene:
        from uavplan.io.foxglove import model_triangles

        for e in scene[-1][1]["entities"]:
            footprints = [np.array([[p["x"], p["y"]] for p in tri["points"]]) for tri in e["triangles"]]
            footprints += [model_triangles(m).reshape(-1, 3)[:, :2] for m in e.get("models", [])]
            for pts in footprints:
                if len(pts):
                    from scipy.spatial import ConvexHull

                    try:
                        hull = pts[ConvexHull(pts).vertices]
                        ax.fill(hull[:, 0], hull[:, 1], color="0.6", alpha=0.6)
                    except Exception:  # noqa: BLE001 - a degenerate footprint is drawn as points
                        ax.plot(pts[:, 0], pts[:, 1], ".", color="0.6", ms=1)
            for c in e["cubes"]:
                p, s = c["pose"]["position"], c["size"]
                ax.add_patch(plt.Rectangle((p["x"] - s["x"] / 2, p["y"] - s["y"] / 2), s["x"], s["y"], color="0.5"))
            for c in e["spheres"] + e["cylinders"]:
                p, s = c["pose"]["position"], c["size"]
                ax.add_patch(plt.Circle((p["x"], p["y"]), s["x"] / 2, color="0.5"))
    for vid in _vehicles(contents):
        poses = contents.messages[f"/{vid}/trajectory"][0][1]["poses"]
        xy = np.array([[q["position"]["x"], q["position"]["y"]] for q in poses])
        ax.plot(xy[:, 0], xy[:, 1], label=vid)
        ax.plot(*xy[0], "ks", ms=4)
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.legend(fontsize=7)
    ax.set_title("top view: obstacles and planned paths")
    written.append(out / "top_view.png")
    fig.savefig(written[-1], dpi=110, bbox_inches="tight")
    plt.close(fig)
    for vid in _vehicles(contents):
        m = [x[1] for x in contents.messages.get(f"/{vid}/margins", [])]
        if not m or "velocity_mps" not in m[0]:
            continue
        t = np.array([x["t_s"] for x in m])
        v = np.array([x["velocity_mps"] for x in m])
        tau = np.array([x["rotor_torques_nm"] for x in m])
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
        for k, name in enumerate("xyz"):
            a1.plot(t, v[:, k], label=f"v_{name}")
            a1.axhline(m[0]["v_max_mps"][k], color="k", lw=0.6)
            a1.axhline(-m[0]["v_max_mps"][k], color="k", lw=0.6)
        a1.set_ylabel("velocity (m/s)")
        a1.legend(fontsize=7)
        a2.plot(t, tau)
        a2.axhline(m[0]["tau_max_nm"], color="k")
        a2.axhline(0.0, color="k")
        a2.set_ylabel("rotor torque (N m)")
        a2.set_xlabel("t (s)")
        fig.suptitle(f"{vid}: speed and rotor torques against their limits")
        written.append(out / f"{vid}_profiles.png")
        fig.savefig(written[-1], dpi=110, bbox_inches="tight")
        plt.close(fig)
    fig, ax = plt.subplots(figsize=(7, 4))
    for vid in _vehicles(contents):
        c = [x[1] for x in contents.messages.get(f"/{vid}/convergence", [])]
        if c:
            ax.plot([x["evaluations"] for x in c], [np.nan if x["best_g"] is None else x["best_g"] for x in c],
                    label=vid)
    ax.set_xlabel("evaluations")
    ax.set_ylabel("best cost g of the vehicle's preference")
    ax.set_yscale("log")
    ax.legend(fontsize=7)
    written.append(out / "convergence.png")
    fig.savefig(written[-1], dpi=110, bbox_inches="tight")
    plt.close(fig)
    return written


def replay(path: Path, *, plots_dir: Path | None = None, flight: Path | None = None, vehicle: str | None = None,
           publish_conf: zenoh.Config | zenoh.Session | None = None, commit_state: str | None = None,
           ros2: Ros2Settings | None = None) -> int:
    """``commit_state``: record in the ledger of that state folder ('' for the default) — the flown figure of
    ``vehicle`` with a flight log, else the archived plans. ``ros2``: with ``publish_conf``, also re-publish the
    plans as ROS 2 topics (:func:`republish_ros2`)."""
    if not path.exists():
        raise ReplayError(f"archive {path} not found")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ArchiveWarning)
        contents = read_archive(path)
    vehicles = _vehicles(contents)
    if not vehicles:  # one line: what is missing, and why when the file is cut short or damaged
        why = f" ({caught[0].message})" if caught else ""
        raise ReplayError(f"archive {path}: no vehicle trajectory in it{why}")
    for w in caught:
        print(f"uavplan-fleet replay: warning: {w.message}", file=sys.stderr)
    summ = contents.messages.get("/fleet/summary")
    print(f"archive {path.name}: {len(vehicles)} vehicles" + ("" if contents.complete else " (unfinished file)"))
    print(f"{'vehicle':10s} {'length m':>9s} {'t_f s':>8s} {'energy':>8s} {'min clear. m':>12s} {'certified':>9s}")
    rows = {v["id"]: v for v in summ[-1][1]["vehicles"]} if summ else {}
    for vid in vehicles:
        r = rows.get(vid) or contents.messages[f"/{vid}/objectives"][0][1]

        def f(x: Any, d: int = 3) -> str:
            return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{d}f}"

        print(f"{vid:10s} {f(r.get('length_m'), 2):>9s} {f(r.get('t_f_s'), 2):>8s} {f(r.get('energy'), 4):>8s} "
              f"{f(r.get('min_clearance_m')):>12s} {str(r.get('certified', '-')):>9s}")
    for vid in vehicles:
        msgs = contents.messages.get(f"/{vid}/aging")
        if msgs and msgs[-1][1].get("increment"):
            a = msgs[-1][1]
            print(f"aging {vid} ({a['serial']}): f5 {a['increment']['f5']:.4f}, worst increment "
                  f"{_worst(a['increment']['damage'])}, worst after {_worst(a['after'])}"
                  f"{' (committed)' if a.get('committed') else ''}")
    if plots_dir is not None:
        for p in plots(contents, plots_dir):
            print(f"wrote {p}")
    if flight is not None:
        vid = vehicle or vehicles[0]
        if vid not in vehicles:
            raise ReplayError(f"vehicle {vid!r} is not in the archive (it has {', '.join(vehicles)})")
        rep = flight_report(contents, vid, flight)
        fa = rep["flown_aging"]
        print(f"flight {flight.name} against {vid}'s plan: tracking error mean {rep['tracking_error_mean_m']:.3f} m, "
              f"rms {rep['tracking_error_rms_m']:.3f} m, max {rep['tracking_error_max_m']:.3f} m; flown length "
              f"{rep['flown_length_m']:.2f} m in {rep['duration_s']:.2f} s, shaft energy estimate "
              f"{rep['flown_energy_estimate_j']:.1f} J, f5 {fa['f5']:.4f}, worst damage "
              f"{_worst(fa['damage'])}")
        print(f"{flight.name}: {rep['log']} aligned by {rep['alignment']} (clock offset "
              f"{rep['clock_offset_s']:.2f} s) against {vid}'s plan: tracking error max "
              f"{rep['tracking_error_max_m']:.3f} m at t = {rep['tracking_error_max_at_s']:.2f} s"
              + (f", yaw error max {rep['yaw_error_max_deg']:.1f} deg at t = {rep['yaw_error_max_at_s']:.2f} s"
                 if "yaw_error_max_deg" in rep else "")
              + (f", logged setpoints within {rep['setpoint_deviation_max_m']:.3f} m of the plan"
                 if "setpoint_deviation_max_m" in rep else ""))
    if commit_state is not None:
        _commit(contents, path, vehicles, commit_state, flown=rep if flight is not None else None)
    if publish_conf is not None:
        import zenoh

        from uavplan.io.zenoh_io import PlanPublisher, wait_for_peers

        site = summ[-1][1]["site"] if summ else "default"
        session = publish_conf if isinstance(publish_conf, zenoh.Session) else zenoh.open(publish_conf)
        try:
            if not isinstance(publish_conf, zenoh.Session):
                wait_for_peers(session, timeout_s=2.0)
            pub = PlanPublisher(session, site)
            n = 0
            for vid in vehicles:
                if f"/{vid}/plan" in contents.messages:
                    pub.publish_plan(vid, contents.messages[f"/{vid}/plan"][0][1])
                    n += 1
            pub.close()
            print(f"re-published {n} plans on uavplan/{site}/<vehicle>/plan, {pub.matched} to a matching "
                  f"subscriber")
            if ros2 is not None:
                ros = republish_ros2(session, contents, site, vehicles, ros2)
                print(f"re-published {ros['sent']} plans as ROS 2 topics under {ros['node'].rsplit('/', 1)[0]} "
                      f"(domain {ros['domain_id']}), {ros['matched']} to a matching subscriber")
        finally:
            session.close()
    return 0


def republish_ros2(session: zenoh.Session, contents: ArchiveContents, site: str, vehicles: list[str],
                   settings: Ros2Settings, *, linger_s: float = 0.0) -> dict[str, Any]:
    """The archived plans as ROS 2 topics (:class:`uavplan.fleet.ros2.Ros2Plans`) from each vehicle's
    ``/<vehicle>/setpoints`` (the plan every 0.1 s) on its mission clock (the plan's ``exports.start_at``, else the
    archive's clock); kept for late joiners for ``linger_s``."""
    from datetime import datetime

    from .ros2 import Ros2Plans, archived_plan, plan_messages

    ros = Ros2Plans(session, site, settings)
    sent = []
    try:
        for vid in vehicles:
            sp, plan = contents.messages.get(f"/{vid}/setpoints"), contents.messages.get(f"/{vid}/plan")
            if not sp or not plan:
                continue
            start = (plan[0][1].get("exports") or {}).get("start_at")
            t0 = (int(datetime.fromisoformat(start.replace("Z", "+00:00")).timestamp()) * 1_000_000_000 if start
                  else int(sp[0][0]))
            t, d = archived_plan([m[1] for m in sp])
            ros.publish_vehicle(vid, *plan_messages(vid, t, d, t0, settings.frame_id))
            sent.append(vid)
        if linger_s > 0:
            import time

            time.sleep(linger_s)
        return ros.record(sent)
    finally:
        ros.close()
