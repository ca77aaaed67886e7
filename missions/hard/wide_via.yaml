# A wide site with via points: 80 m across, a via point and six free waypoints (nine knots), where swarm fits
# leave the SVR's closed form for the QP; plans must not depend on where they were computed.
version: 1
site:
  name: wide-via
  origin: {latitude_deg: 46.6167, longitude_deg: 14.2650, altitude_amsl_m: 446.0}
  bounds: {min_enu_m: [-40, -40, 0], max_enu_m: [40, 40, 20]}
obstacles:
  - {name: block, box: {center_m: [0, 0, 5], size_m: [8, 8, 10]}}
vehicles:
  - id: tour
    start: {position_m: [-35, -30, 4], yaw_deg: 0}
    goal: {position_m: [35, 30, 4], yaw_deg: 90}
    via: [{position_m: [30, -30, 4], yaw_deg: 90}]
planner: {seed: 0, waypoints: 6}
outputs: {dir: out/wide-via}
