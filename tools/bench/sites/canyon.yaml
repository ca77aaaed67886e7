# Urban canyon: four 12 m blocks, 15 m tall, leave 3.5 m streets crossing at the origin; the flight volume ends
# below the roofs. Three vehicles share the streets; one lands 0.85 m from a wall.
version: 1
site:
  name: canyon
  origin: {latitude_deg: 48.2082, longitude_deg: 16.3738, altitude_amsl_m: 190.0}
  bounds: {min_enu_m: [-28, -28, 0], max_enu_m: [28, 28, 9]}
obstacles:
  - {name: block-ne, box: {center_m: [7.75, 7.75, 7.5], size_m: [12, 12, 15]}}
  - {name: block-nw, box: {center_m: [-7.75, 7.75, 7.5], size_m: [12, 12, 15]}}
  - {name: block-se, box: {center_m: [7.75, -7.75, 7.5], size_m: [12, 12, 15]}}
  - {name: block-sw, box: {center_m: [-7.75, -7.75, 7.5], size_m: [12, 12, 15]}}
  - {name: lamp, cylinder: {center_xy_m: [-20, 1.2], radius_m: 0.15, z_min_m: 0, z_max_m: 6}}
vehicles:
  - {id: east, start: {position_m: [-25, 0, 4]}, goal: {position_m: [25, 0.5, 4]}, fixed_altitude: true, priority: 2}
  - {id: north, start: {position_m: [0, -25, 5], yaw_deg: 90}, goal: {position_m: [0, 25, 5], yaw_deg: 90},
     fixed_altitude: true, priority: 1}
  - id: wall
    start: {position_m: [-24, -20, 3]}
    goal: {position_m: [-0.9, -8, 3], yaw_deg: 90}       # 0.85 m from block-sw's east face
    fixed_altitude: true
planner: {particles: 32, iterations: 60, subproblems: 8, seed: 11, waypoints: 4}
deconfliction: {separation_margin_m: 0.5, max_rounds: 3}
