# Riverside logistics yard: five quadrotors on crossing routes among buildings, trees and a water tower.
# Positions are ENU metres from the geodetic origin below (z up, ground at z = 0); yaw in degrees.
version: 1
site:
  name: riverside
  origin: {latitude_deg: 46.6167, longitude_deg: 14.2650, altitude_amsl_m: 446.0}   # Klagenfurt, Austria
  bounds: {min_enu_m: [-42, -42, 0], max_enu_m: [42, 42, 30]}
environment: {temperature_c: 12.0, relative_humidity_pct: 70.0, wind_mps: 3.0, corrosivity: C3}
airframes:
  - name: heavy
    mass_kg: 0.72
    v_max_mps: [2.0, 2.0, 1.0]
    serial: HV-0001
obstacles:
  - {name: hangar, mesh: {file: meshes/hangar.stl, position_m: [-16, 12, 0], rpy_deg: [0, 0, 20]}}
  - {name: tower, mesh: {file: meshes/tower.obj, position_m: [12, 14, 0]}}
  - {name: warehouse, mesh: {file: meshes/warehouse.ply, position_m: [13, -15, 0], rpy_deg: [0, 0, 30]}}
  - {name: oak, mesh: {file: meshes/tree.glb, position_m: [-4, -6, 0]}}
  - {name: birch, mesh: {file: meshes/tree.glb, position_m: [3, 2, 0], scale: 0.9}}
  - {name: water_tower, mesh: {file: meshes/water_tower.stl, position_m: [-20, -18, 0]}}
  - {name: container, box: {center_m: [26, 2, 1.3], size_m: [6, 2.5, 2.6], yaw_deg: 90}}
  - {name: mast, cylinder: {center_xy_m: [-2, 22], radius_m: 0.4, z_min_m: 0, z_max_m: 18}}
vehicles:
  - id: uav1
    start: {position_m: [-38, 0, 8], yaw_deg: 0}
    goal: {position_m: [38, 0, 8], yaw_deg: 0}
    priority: 2
  - id: uav2
    start: {position_m: [38, 1, 8], yaw_deg: 180}    # head-on against uav1: forces deconfliction
    goal: {position_m: [-38, -1, 8], yaw_deg: 180}
    priority: 1
  - id: uav3
    airframe: heavy
    start: {position_m: [1, -38, 6], yaw_deg: 90}
    goal: {position_m: [-1, 38, 7], yaw_deg: 90}
  - id: uav4
    start: {position_m: [-34, -34, 6], yaw_deg: 45}
    goal: {position_m: [34, 34, 6], yaw_deg: 45}
    weighting: {preference: {length: 2, harshness: 1, time: 3, energy: 1, aging: 1}}
  - id: uav5
    start: {position_m: [34, -34, 6], yaw_deg: 135}   # crosses uav4 over the yard's centre
    goal: {position_m: [-34, 34, 6], yaw_deg: 135}
    safety_radius_m: 0.4
    weighting: {preference: {length: 1, harshness: 2, time: 1, energy: 3, aging: 1}}
planner: {particles: 48, iterations: 100, subproblems: 8, seed: 7, method: svr, time_law: cruise, waypoints: 4}
deconfliction: {separation_margin_m: 0.5, max_rounds: 3}
outputs: {dir: out/riverside}
