# Harbour terrace: the flight volume starts 1.5 m above the ground (the quay's railings and the people on it),
# a kiosk, two lamp posts and a tree on the quay; four vehicles take off from the quay, cross and land on it.
version: 1
site:
  name: terrace
  origin: {latitude_deg: 53.5461, longitude_deg: 9.9661, altitude_amsl_m: 5.0}
  bounds: {min_enu_m: [-24, -24, 1.5], max_enu_m: [24, 24, 12]}
obstacles:
  - {name: kiosk, box: {center_m: [0, 0, 2], size_m: [4, 3, 4], yaw_deg: 20}}
  - {name: lamp-w, cylinder: {center_xy_m: [-8, 2], radius_m: 0.2, z_min_m: 0, z_max_m: 6}}
  - {name: lamp-e, cylinder: {center_xy_m: [8, -2], radius_m: 0.2, z_min_m: 0, z_max_m: 6}}
  - {name: plane-tree, sphere: {center_m: [-6, -10, 5], radius_m: 2.5}}
  - {name: trunk, cylinder: {center_xy_m: [-6, -10], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
vehicles:
  - {id: quay-east, start: {position_m: [-20, 0.5, 3]}, goal: {position_m: [20, -0.5, 3]}, fixed_altitude: true,
     priority: 3}
  - {id: quay-west, start: {position_m: [20, 2.5, 3.5], yaw_deg: 180}, goal: {position_m: [-20, 2.5, 3.5],
     yaw_deg: 180}, fixed_altitude: true, priority: 2}
  - {id: ferry, start: {position_m: [2, -20, 2.5], yaw_deg: 90}, goal: {position_m: [-2, 20, 2.5], yaw_deg: 90},
     fixed_altitude: true, priority: 1}
  - {id: low-hop, start: {position_m: [-14, -16, 2]}, goal: {position_m: [14, 16, 4]}}
planner: {particles: 32, iterations: 60, subproblems: 8, seed: 6, waypoints: 4}
deconfliction: {separation_margin_m: 0.5, max_rounds: 3}
