# Over a wall: a wall across the whole site; the only way from one side to the other is over it.
version: 1
site:
  name: over-wall
  origin: {latitude_deg: 46.6167, longitude_deg: 14.2650, altitude_amsl_m: 446.0}
  bounds: {min_enu_m: [-20, -15, 0], max_enu_m: [20, 15, 10]}
obstacles:
  - {name: wall, box: {center_m: [0, 0, 4], size_m: [0.6, 30.5, 8]}}
vehicles:
  - id: hop
    start: {position_m: [-16, -6, 2], yaw_deg: 0}
    goal: {position_m: [17, 8, 2], yaw_deg: 0}
planner: {seed: 0}
outputs: {dir: out/over-wall}
