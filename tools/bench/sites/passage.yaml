# A narrow passage: two 14 m walls leave a 3 m wide lane between them (the walls as tall as the flight volume);
# two vehicles go through it in opposite directions (head-on in the lane), a third follows the first, and a
# fourth crosses the lane's mouth.
version: 1
site:
  name: passage
  origin: {latitude_deg: 47.3769, longitude_deg: 8.5417, altitude_amsl_m: 408.0}
  bounds: {min_enu_m: [-22, -16, 0], max_enu_m: [22, 16, 10]}
obstacles:
  - {name: wall-north, box: {center_m: [0, 2.5, 6], size_m: [14, 2, 12]}}
  - {name: wall-south, box: {center_m: [0, -2.5, 6], size_m: [14, 2, 12]}}
  - {name: bollard, cylinder: {center_xy_m: [-10, 0.6], radius_m: 0.25, z_min_m: 0, z_max_m: 1.5}}
vehicles:
  - {id: eastbound, start: {position_m: [-19, 0, 3]}, goal: {position_m: [19, 0, 3]}, fixed_altitude: true,
     priority: 3}
  - {id: westbound, start: {position_m: [19, 0.4, 3], yaw_deg: 180}, goal: {position_m: [-19, 0.4, 3],
     yaw_deg: 180}, fixed_altitude: true, priority: 2}
  - {id: follower, start: {position_m: [-19, -4, 4.5]}, goal: {position_m: [19, 4, 4.5]}, fixed_altitude: true,
     priority: 1}
  - {id: mouth, start: {position_m: [12, -13, 2.5], yaw_deg: 90}, goal: {position_m: [12, 13, 2.5],
     yaw_deg: 90}, fixed_altitude: true}
planner: {particles: 32, iterations: 60, subproblems: 8, seed: 8, waypoints: 4}
deconfliction: {separation_margin_m: 0.5, max_rounds: 3}
