"""``python -m tools.bench limits``: peak memory and wall time of ``uavplan-fleet plan`` at the mission limits
(``fleet/mission/limits.py``) and the error for a mission just beyond each.

Missions: one vehicle crossing a site with (a) one closed mesh of just under MAX_TRIANGLES_PER_MESH triangles
(a UV sphere, 12 m radius), (b) MAX_OBSTACLES small spheres, (c) two meshes of the per-mesh limit (the per-site
limit); and each one just beyond. Every run is its own process (peak RSS from ``getrusage`` of the child).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

BASE: dict[str, Any] = {
    "version": 1,
    "site": {"name": "limits", "origin": {"latitude_deg": 46.6, "longitude_deg": 14.2, "altitude_amsl_m": 446.0},
             "bounds": {"min_enu_m": [-40, -40, 0], "max_enu_m": [40, 40, 30]}},
    "vehicles": [{"id": "uav1", "start": {"position_m": [-35, -30, 5], "yaw_deg": 0},
                  "goal": {"position_m": [35, -30, 5], "yaw_deg": 0}}],
    "planner": {"particles": 16, "iterations": 20, "subproblems": 4, "seed": 1, "waypoints": 3},
}


def sphere_stl(path: Path, triangles: int, *, above: bool, radius_m: float = 12.0) -> int:
    """A closed UV sphere as binary STL with the most faces <= ``triangles`` (``above``: the fewest faces >
    ``triangles``); returns its face count."""
    import trimesh

    def faces(n: int) -> int:
        return len(trimesh.creation.uv_sphere(radius=radius_m, count=[n, n]).faces)

    n = max(3, int(32 * (triangles / faces(32)) ** 0.5))
    while faces(n) > triangles:
        n -= 1
    while faces(n + 1) <= triangles:
        n += 1
    if above:
        n += 1
    trimesh.creation.uv_sphere(radius=radius_m, count=[n, n]).export(path)
    return faces(n)


def run(folder: Path, doc: dict[str, Any], name: str) -> dict[str, Any]:
    path = folder / f"{name}.json"
    path.write_text(json.dumps(doc))
    t0 = time.perf_counter()
    # GNU time reports the command's own peak RSS: Linux carries a process's high-water mark across exec, so
    # this process (which built the meshes) must not be the command's direct parent
    rss_file = folder / f"{name}.rss"
    proc = subprocess.run(["/usr/bin/time", "-f", "%M", "-o", str(rss_file), sys.executable, "-m",
                           "uavplan.fleet.cli", "plan", str(path), "-o", str(folder / f"out-{name}"), "--no-publish"],
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                          env={**os.environ, "UAVPLAN_CACHE": str(folder / "cache")})
    wall = time.perf_counter() - t0
    stderr, code = proc.stderr, proc.returncode
    rss = int(rss_file.read_text().split()[-1])  # KiB
    lines = stderr.strip().splitlines()
    return {"case": name, "exit": code, "wall_s": round(wall, 1), "peak_rss_mib": round(rss / 1024),
            "stderr": lines[-1][:300] if lines else ""}


def main(argv: list[str] | None = None) -> int:
    from uavplan.fleet.mission import limits

    ap = argparse.ArgumentParser(prog="python -m tools.bench limits", description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", default=None, help="run only the cases whose name contains this")
    args = ap.parse_args(argv)
    folder = Path(tempfile.mkdtemp(prefix="uavplan-limits-"))
    mesh_at = sphere_stl(folder / "at.stl", limits.MAX_TRIANGLES_PER_MESH, above=False)
    beyond = sphere_stl(folder / "beyond.stl", limits.MAX_TRIANGLES_PER_MESH, above=True)
    print(f"meshes: {mesh_at} and {beyond} triangles; limits: {limits.MAX_TRIANGLES_PER_MESH} per mesh, "
          f"{limits.MAX_TRIANGLES_PER_SITE} per site, {limits.MAX_OBSTACLES} obstacles")

    def with_obstacles(obstacles: list[dict[str, Any]]) -> dict[str, Any]:
        return {**BASE, "obstacles": obstacles}

    def mesh(file: str, x: float, y: float = 10.0) -> dict[str, Any]:
        return {"name": f"m{int(x)}", "mesh": {"file": str(folder / file), "position_m": [x, y, 0]}}

    def spheres(n: int) -> list[dict[str, Any]]:
        return [{"name": f"s{i}", "sphere": {"center_m": [-38 + (i % 50) * 1.5, -20 + (i // 50) * 1.4, 20],
                                              "radius_m": 0.2}} for i in range(n)]

    cases = {
        "mesh at the per-mesh limit": with_obstacles([mesh("at.stl", 0)]),
        "mesh beyond the per-mesh limit": with_obstacles([mesh("beyond.stl", 0)]),
        "two meshes at the per-site limit": with_obstacles([mesh("at.stl", -14), mesh("at.stl", 14)]),
        "three meshes beyond the per-site limit": with_obstacles([mesh("at.stl", -26), mesh("at.stl", 0),
                                                                  mesh("at.stl", 26)]),
        "obstacles at the limit": with_obstacles(spheres(limits.MAX_OBSTACLES)),
        "obstacles beyond the limit": with_obstacles(spheres(limits.MAX_OBSTACLES + 1)),
        "millimetre mesh": with_obstacles([{**mesh("at.stl", 0), "mesh": {**mesh("at.stl", 0)["mesh"],
                                                                            "scale": 1000}}]),
    }
    rows = []
    for name, doc in cases.items():
        if args.only and args.only not in name:
            continue
        rows.append(run(folder, doc, name.replace(" ", "-")))
        r = rows[-1]
        print(f"{name:40s} exit {r['exit']}  {r['wall_s']:7.1f} s  peak {r['peak_rss_mib']} MiB  {r['stderr']}",
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
