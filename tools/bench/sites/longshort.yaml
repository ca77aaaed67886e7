# A 200 m route across a logistics park with warehouses and masts, a 2.5 m hop beside a container, and a
# vehicle that crosses the long route.
version: 1
site:
  name: longshort
  origin: {latitude_deg: 45.46, longitude_deg: 9.19, altitude_amsl_m: 120.0}
  bounds: {min_enu_m: [-90, -90, 0], max_enu_m: [90, 90, 25]}
obstacles:
  - {name: warehouse-a, box: {center_m: [-40, -28, 7], size_m: [24, 14, 14], yaw_deg: 35}}
  - {name: warehouse-b, box: {center_m: [12, 10, 8], size_m: [20, 16, 16], yaw_deg: 35}}
  - {name: warehouse-c, box: {center_m: [52, 40, 6], size_m: [18, 12, 12], yaw_deg: 35}}
  - {name: mast-1, cylinder: {center_xy_m: [-12, -8], radius_m: 0.5, z_min_m: 0, z_max_m: 24}}
  - {name: mast-2, cylinder: {center_xy_m: [30, 26], radius_m: 0.5, z_min_m: 0, z_max_m: 24}}
  - {name: container, box: {center_m: [-30, 30, 1.3], size_m: [6, 2.4, 2.6]}}
vehicles:
  - {id: long, start: {position_m: [-80, -60, 10]}, goal: {position_m: [80, 60, 10]}, t_max_s: 300, priority: 2}
  - {id: hop, start: {position_m: [-31.5, 32.2, 3]}, goal: {position_m: [-29.2, 33.2, 3]}, fixed_altitude: true, priority: 1}
  - {id: cross, start: {position_m: [-60, 70, 9]}, goal: {position_m: [60, -70, 9]}, t_max_s: 300}
planner: {particles: 32, iterations: 60, subproblems: 8, seed: 4, waypoints: 5}
deconfliction: {separation_margin_m: 0.5, max_rounds: 3}
