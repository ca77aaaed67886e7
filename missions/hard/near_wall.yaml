# A goal 1 m from a wall: land-in-front-of-the-door style arrival at a building face, from round the corner.
version: 1
site:
  name: near-wall
  origin: {latitude_deg: 46.6167, longitude_deg: 14.2650, altitude_amsl_m: 446.0}
  bounds: {min_enu_m: [-25, -25, 0], max_enu_m: [25, 25, 20]}
obstacles:
  - {name: hall, box: {center_m: [0, 8, 6], size_m: [20, 12, 12]}}
vehicles:
  - id: door
    start: {position_m: [-18, 18, 4], yaw_deg: 0}
    goal: {position_m: [3, 1, 2], yaw_deg: 90}
  - id: corner
    start: {position_m: [18, 20, 8], yaw_deg: 180}
    goal: {position_m: [-11, 1, 5], yaw_deg: -90}
planner: {seed: 0}
outputs: {dir: out/near-wall}
