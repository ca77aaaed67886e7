# Exclusion zones: a long route (192 m) across a fenced field with a no-fly block in its way and a floor of 1 m.
version: 1
site:
  name: exclusion-zone
  origin: {latitude_deg: 46.6167, longitude_deg: 14.2650, altitude_amsl_m: 446.0}
  bounds: {min_enu_m: [-100, -55, 0], max_enu_m: [100, 55, 40]}
  geofence:
    polygon_enu_m: [[-100, -55], [100, -55], [100, 55], [-100, 55]]
    floor_m: 1.0
    ceiling_m: 30.0
    exclusions:
      - {name: depot, polygon_enu_m: [[-20, -55], [20, -55], [20, 25], [-20, 25]]}
vehicles:
  - id: long
    start: {position_m: [-96, -20, 3], yaw_deg: 0}
    goal: {position_m: [96, -20, 3], yaw_deg: 0}
  - id: low
    start: {position_m: [-60, 40, 1.5], yaw_deg: 0}
    goal: {position_m: [-30, 40, 1.5], yaw_deg: 0}
planner: {seed: 0}
outputs: {dir: out/exclusion-zone}
