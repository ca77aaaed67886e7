# Under a bridge: a deck across the whole site on four piers, with the fence's ceiling just above it; the way
# across is under the deck, between the piers, in one straight flight or with a via point.
version: 1
site:
  name: under-bridge
  origin: {latitude_deg: 46.6167, longitude_deg: 14.2650, altitude_amsl_m: 446.0}
  bounds: {min_enu_m: [-20, -20, 0], max_enu_m: [20, 20, 12]}
  geofence:
    polygon_enu_m: [[-20, -20], [20, -20], [20, 20], [-20, 20]]
    ceiling_m: 7.4
obstacles:
  - {name: deck, box: {center_m: [0, 0, 6.5], size_m: [4, 40, 1]}}
  - {name: pier-a, box: {center_m: [0, -12, 3], size_m: [3, 1.5, 6]}}
  - {name: pier-b, box: {center_m: [0, -4, 3], size_m: [3, 1.5, 6]}}
  - {name: pier-c, box: {center_m: [0, 4, 3], size_m: [3, 1.5, 6]}}
  - {name: pier-d, box: {center_m: [0, 12, 3], size_m: [3, 1.5, 6]}}
vehicles:
  - id: low
    start: {position_m: [-15, -4, 6.8], yaw_deg: 0}
    goal: {position_m: [15, -4.5, 6.8], yaw_deg: 0}
    priority: 1
  - id: through
    start: {position_m: [-15, 9, 3], yaw_deg: 0}
    goal: {position_m: [15, -9, 3], yaw_deg: 180}
    via: [{position_m: [0, 8, 2.5], yaw_deg: 90}]
planner: {seed: 0}
outputs: {dir: out/under-bridge}
