# A mission that uses every section and every optional field.
version: 1
site:
  name: harbour
  origin: {latitude_deg: 47.0, longitude_deg: 8.5, altitude_amsl_m: 410.0}
  bounds: {min_enu_m: [-60, -60, 0], max_enu_m: [60, 60, 40]}
  geofence:
    polygon_enu_m: [[-50, -50], [50, -50], [50, 50], [-50, 50]]
    floor_m: 0.0
    ceiling_m: 35.0
    exclusions:
      - {name: depot, polygon_enu_m: [[40, 40], [48, 40], [48, 48]], z_min_m: 0.0, z_max_m: 20.0}
environment:
  temperature_c: 21.5
  relative_humidity_pct: 70.0
  wind_mps: 3.0
  corrosivity: C4
airframes:
  - name: heavy
    mass_kg: 0.8
    ixx_kg_m2: 0.08
    iyy_kg_m2: 0.08
    izz_kg_m2: 0.15
    gravity_mps2: 9.806
    drag_coef_nms2: 7.5e-7
    thrust_coef_ns2: 3.13e-5
    arm_m: 0.25
    tau_max_nm: 0.07
    v_max_mps: [2.0, 2.0, 1.0]
    serial: HV-0001
    aging: {arm_section_modulus_m3: 8.78e-08, sn_detail_category_pa: 36000000.0, sn_cycles_at_category: 2000000.0, sn_slope: 3.0, bearing_dynamic_load_n: 624.0, bearing_life_exponent: 3.0, pack_energy_j: 87912.0, drive_efficiency: 0.75, avionics_power_w: 5.0, start_soc: 0.95, battery_kd1: 140000.0, battery_kd2: -0.501, battery_kd3: -123000.0, battery_k_temperature: 0.0693, battery_reference_temperature_c: 25.0, battery_k_soc: 1.04, battery_reference_soc: 0.5, battery_calendar_per_s: 4.14e-10, battery_alpha_sei: 0.0575, battery_beta_sei: 121.0, battery_end_of_life_capacity: 0.8, rated_exposure_life_s: 3600000.0, activation_energy_ev: 0.7, peck_exponent: 3.0, reference_temperature_c: 25.0, reference_humidity_pct: 50.0, corrosivity_c1: 0.8, corrosivity_c2: 1.0, corrosivity_c3: 1.3, corrosivity_c4: 1.7, corrosivity_c5: 2.2, corrosivity_cx: 3.0, reference_hover_s: 60.0, derate_headroom_per_damage: 0.5, retire_damage: 1.0}
obstacles:
  - name: hangar
    mesh: {file: meshes/cube.obj, position_m: [10, 5, 0], rpy_deg: [0, 0, 30], scale: [8, 12, 6]}
  - {name: tower, box: {center_m: [0, 20, 10], size_m: [4, 4, 20], yaw_deg: 15}}
  - {name: tree, sphere: {center_m: [-20, 5, 3], radius_m: 2}}
  - {name: pole, cylinder: {center_xy_m: [1, -20], radius_m: 0.3, z_min_m: 0, z_max_m: 12}}
packs:
  - {serial: PK-0001, chemistry: lmo, battery_model: xu, storage_soc: 0.6, storage_temperature_c: 15.0}
vehicles:
  - id: uav1
    airframe: heavy
    pack: PK-0001
    start: {position_m: [0, 0, 2], yaw_deg: 0}
    goal: {position_m: [30, 30, 2], yaw_deg: 90}
    via: [{position_m: [15, -10, 2], yaw_deg: 45}]
    safety_radius_m: 0.4
    t_max_s: 120
    energy_budget_j: 5000
    fixed_altitude: true
    priority: 2
    weighting:
      preference: {length: 2, harshness: 1, time: 1, energy: 0.5, aging: 0}
      alpha: 0.3
      beta: 50.0
      omega: {obstacle: 2, velocity_x: 1, velocity_y: 1, velocity_z: 1, torque: 1, bounds: 1, boundary: 3, separation: 2, energy_budget: 1.5, geofence: 2}
  - id: uav2
    serial: RS-0002
    start: {position_m: [5, 0, 2]}
    goal: {position_m: [-30, 30, 5], yaw_deg: -90, yaw_turn: counterclockwise}
    mavlink_system_id: 12
planner: {particles: 24, iterations: 10, subproblems: 4, seed: 7, method: bspline, time_law: linear, waypoints: 4,
          retime: false}
deconfliction: {separation_margin_m: 0.8, max_rounds: 5}
outputs:
  dir: out/harbour
  setpoint_rate_hz: 100
  zenoh: {mode: client, connect: ["tcp/192.168.1.10:7447"], listen: ["tcp/127.0.0.1:0"]}
  start_at: "2026-05-01T09:30:00Z"
  setpoint_frame: global
  autopilot: {acceleration_mps2: 1.5, acceptance_radius_m: 0.3, takeoff_speed_mps: 1.2, landing_speed_mps: 0.6,
              tracking_allowance_m: 0.2, mission_tracking_allowance_m: 0.4, loop_frequency_radps: 1.6,
              loop_damping: 0.5, jerk_mps3: 5.0, timing_allowance_s: 0.8}
  ros2: {topics: true, bag: true, domain_id: 7, frame_id: odom, humble: true}
