# The seed paper's Table 2 mission (Salamat & Tonello): one Table 1 quadrotor from (0, 0, 2) m to (6, 6, 2) m
# at fixed altitude, v_max 2 m/s per axis, safety radius 0.3 m, through four vertical cylinders and a sphere.
# Same scenario as uavplan.scenarios.paper_problem(); the obstacle layout is ours (the paper's Fig. 2
# positions are not in its text). Positions are ENU metres in the site frame, angles degrees.
version: 1

site:
  name: paper
  # The paper gives no location. This origin is a plausible one: Klagenfurt, Austria (46.6167 N, 14.2650 E,
  # 446 m above mean sea level).
  origin: {latitude_deg: 46.6167, longitude_deg: 14.2650, altitude_amsl_m: 446.0}
  bounds: {min_enu_m: [-1.0, -1.0, 0.0], max_enu_m: [7.0, 7.0, 4.0]}

obstacles:
  # vertical cylinders without z limits: infinite in z, the paper's 2-D obstacles
  - {name: cyl_a, cylinder: {center_xy_m: [1.8, 1.2], radius_m: 0.7}}
  - {name: cyl_b, cylinder: {center_xy_m: [2.9, 3.7], radius_m: 0.8}}
  - {name: cyl_c, cylinder: {center_xy_m: [5.7, 1.7], radius_m: 0.6}}
  - {name: cyl_d, cylinder: {center_xy_m: [0.6, 2.6], radius_m: 0.6}}
  - {name: sphere_e, sphere: {center_m: [4.8, 4.3, 2.0], radius_m: 0.8}}

vehicles:
  - id: uav1
    airframe: table1          # Table 1; its v_max is 2 m/s on every axis
    start: {position_m: [0.0, 0.0, 2.0], yaw_deg: 0.0}
    goal: {position_m: [6.0, 6.0, 2.0], yaw_deg: 0.0}
    safety_radius_m: 0.3
    fixed_altitude: true
    weighting:                # equal preference over length, harshness, time, energy, aging
      alpha: 0.5
      beta: 100.0

planner: {particles: 48, iterations: 100, subproblems: 8, seed: 0, method: svr, time_law: cruise, waypoints: 3}
