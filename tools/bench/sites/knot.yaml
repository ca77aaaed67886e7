# A knot of crossing and head-on pairs over an open square with a fountain: two head-on pairs on one line each
# (0.4 m apart sideways), two diagonals crossing at the centre, and a pair that crosses at right angles off the
# centre, all at about one altitude.
version: 1
site:
  name: knot
  origin: {latitude_deg: 41.9028, longitude_deg: 12.4964, altitude_amsl_m: 20.0}
  bounds: {min_enu_m: [-26, -26, 0], max_enu_m: [26, 26, 11]}
obstacles:
  - {name: fountain, cylinder: {center_xy_m: [0, 0], radius_m: 1.5, z_min_m: 0, z_max_m: 2.5}}
  - {name: obelisk, box: {center_m: [9, 9, 5], size_m: [1.2, 1.2, 10]}}
vehicles:
  - {id: east, start: {position_m: [-22, 0.2, 4]}, goal: {position_m: [22, 0.2, 4]}, fixed_altitude: true,
     priority: 8}
  - {id: west, start: {position_m: [22, -0.2, 4], yaw_deg: 180}, goal: {position_m: [-22, -0.2, 4],
     yaw_deg: 180}, fixed_altitude: true, priority: 7}
  - {id: north, start: {position_m: [0.2, -22, 4.5], yaw_deg: 90}, goal: {position_m: [0.2, 22, 4.5],
     yaw_deg: 90}, fixed_altitude: true, priority: 6}
  - {id: south, start: {position_m: [-0.2, 22, 4.5], yaw_deg: -90}, goal: {position_m: [-0.2, -22, 4.5],
     yaw_deg: -90}, fixed_altitude: true, priority: 5}
  - {id: diag-ne, start: {position_m: [-18, -18, 5]}, goal: {position_m: [18, 18, 5]}, fixed_altitude: true,
     priority: 4}
  - {id: diag-nw, start: {position_m: [18, -18, 5], yaw_deg: 135}, goal: {position_m: [-18, 18, 5],
     yaw_deg: 135}, fixed_altitude: true, priority: 3}
  - {id: cross-a, start: {position_m: [-20, 12, 3.5]}, goal: {position_m: [20, 12, 3.5]}, fixed_altitude: true,
     priority: 2}
  - {id: cross-b, start: {position_m: [-12, -20, 3.5], yaw_deg: 90}, goal: {position_m: [-12, 20, 3.5],
     yaw_deg: 90}, fixed_altitude: true, priority: 1}
planner: {particles: 32, iterations: 60, subproblems: 8, seed: 9, waypoints: 4}
deconfliction: {separation_margin_m: 0.5, max_rounds: 3}
