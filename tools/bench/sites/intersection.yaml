# Eight vehicles at one intersection: two head-on pairs (east/west, north/south, 0.5 m apart laterally) and two
# overtaking pairs (a fast vehicle starts 6 m behind a slow one on the same line), among four corner buildings.
version: 1
site:
  name: intersection
  origin: {latitude_deg: 52.52, longitude_deg: 13.405, altitude_amsl_m: 35.0}
  bounds: {min_enu_m: [-34, -34, 0], max_enu_m: [34, 34, 10]}
obstacles:
  - {name: corner-ne, box: {center_m: [14, 14, 6], size_m: [16, 16, 12]}}
  - {name: corner-nw, box: {center_m: [-14, 14, 6], size_m: [16, 16, 12]}}
  - {name: corner-se, box: {center_m: [14, -14, 6], size_m: [16, 16, 12]}}
  - {name: corner-sw, box: {center_m: [-14, -14, 6], size_m: [16, 16, 12]}}
vehicles:
  - {id: east, start: {position_m: [-31, 0.25, 4]}, goal: {position_m: [31, 0.25, 4]}, priority: 8}
  - {id: west, start: {position_m: [31, -0.25, 4], yaw_deg: 180}, goal: {position_m: [-31, -0.25, 4], yaw_deg: 180}, priority: 7}
  - {id: north, start: {position_m: [0.25, -31, 5], yaw_deg: 90}, goal: {position_m: [0.25, 31, 5], yaw_deg: 90}, priority: 6}
  - {id: south, start: {position_m: [-0.25, 31, 5], yaw_deg: -90}, goal: {position_m: [-0.25, -31, 5], yaw_deg: -90}, priority: 5}
  - id: east-fast
    start: {position_m: [-31, 2.5, 6]}
    goal: {position_m: [31, 2.5, 6]}
    priority: 4
    weighting: {preference: {time: 5, energy: 1}}
  - id: east-slow
    start: {position_m: [-25, 2.5, 6]}
    goal: {position_m: [25, 2.5, 6]}
    priority: 3
    weighting: {preference: {time: 0.2, energy: 5}}
  - id: north-fast
    start: {position_m: [-2.5, -31, 3], yaw_deg: 90}
    goal: {position_m: [-2.5, 31, 3], yaw_deg: 90}
    priority: 2
    weighting: {preference: {time: 5, energy: 1}}
  - id: north-slow
    start: {position_m: [-2.5, -25, 3], yaw_deg: 90}
    goal: {position_m: [-2.5, 25, 3], yaw_deg: 90}
    priority: 1
    weighting: {preference: {time: 0.2, energy: 5}}
planner: {particles: 32, iterations: 60, subproblems: 8, seed: 2, waypoints: 4}
deconfliction: {separation_margin_m: 0.5, max_rounds: 3}
