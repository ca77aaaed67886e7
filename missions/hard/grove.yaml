# Grove: an orchard of trunks (cylinders) under canopies (spheres), rows 5 m apart; vehicles fly through between
# the rows below the canopies and diagonally across them.
version: 1
site:
  name: grove
  origin: {latitude_deg: 46.6167, longitude_deg: 14.2650, altitude_amsl_m: 446.0}
  bounds: {min_enu_m: [-18, -18, 0], max_enu_m: [18, 18, 12]}
obstacles:
  - {name: t00, cylinder: {center_xy_m: [-10, -10], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c00, sphere: {center_m: [-10, -10, 5], radius_m: 1.8}}
  - {name: t01, cylinder: {center_xy_m: [-10, -5], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c01, sphere: {center_m: [-10, -5, 5], radius_m: 1.8}}
  - {name: t02, cylinder: {center_xy_m: [-10, 0], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c02, sphere: {center_m: [-10, 0, 5], radius_m: 1.8}}
  - {name: t03, cylinder: {center_xy_m: [-10, 5], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c03, sphere: {center_m: [-10, 5, 5], radius_m: 1.8}}
  - {name: t04, cylinder: {center_xy_m: [-10, 10], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c04, sphere: {center_m: [-10, 10, 5], radius_m: 1.8}}
  - {name: t10, cylinder: {center_xy_m: [-5, -10], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c10, sphere: {center_m: [-5, -10, 5], radius_m: 1.8}}
  - {name: t11, cylinder: {center_xy_m: [-5, -5], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c11, sphere: {center_m: [-5, -5, 5], radius_m: 1.8}}
  - {name: t12, cylinder: {center_xy_m: [-5, 0], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c12, sphere: {center_m: [-5, 0, 5], radius_m: 1.8}}
  - {name: t13, cylinder: {center_xy_m: [-5, 5], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c13, sphere: {center_m: [-5, 5, 5], radius_m: 1.8}}
  - {name: t14, cylinder: {center_xy_m: [-5, 10], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c14, sphere: {center_m: [-5, 10, 5], radius_m: 1.8}}
  - {name: t20, cylinder: {center_xy_m: [0, -10], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c20, sphere: {center_m: [0, -10, 5], radius_m: 1.8}}
  - {name: t21, cylinder: {center_xy_m: [0, -5], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c21, sphere: {center_m: [0, -5, 5], radius_m: 1.8}}
  - {name: t22, cylinder: {center_xy_m: [0, 0], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c22, sphere: {center_m: [0, 0, 5], radius_m: 1.8}}
  - {name: t23, cylinder: {center_xy_m: [0, 5], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c23, sphere: {center_m: [0, 5, 5], radius_m: 1.8}}
  - {name: t24, cylinder: {center_xy_m: [0, 10], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c24, sphere: {center_m: [0, 10, 5], radius_m: 1.8}}
  - {name: t30, cylinder: {center_xy_m: [5, -10], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c30, sphere: {center_m: [5, -10, 5], radius_m: 1.8}}
  - {name: t31, cylinder: {center_xy_m: [5, -5], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c31, sphere: {center_m: [5, -5, 5], radius_m: 1.8}}
  - {name: t32, cylinder: {center_xy_m: [5, 0], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c32, sphere: {center_m: [5, 0, 5], radius_m: 1.8}}
  - {name: t33, cylinder: {center_xy_m: [5, 5], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c33, sphere: {center_m: [5, 5, 5], radius_m: 1.8}}
  - {name: t34, cylinder: {center_xy_m: [5, 10], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c34, sphere: {center_m: [5, 10, 5], radius_m: 1.8}}
  - {name: t40, cylinder: {center_xy_m: [10, -10], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c40, sphere: {center_m: [10, -10, 5], radius_m: 1.8}}
  - {name: t41, cylinder: {center_xy_m: [10, -5], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c41, sphere: {center_m: [10, -5, 5], radius_m: 1.8}}
  - {name: t42, cylinder: {center_xy_m: [10, 0], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c42, sphere: {center_m: [10, 0, 5], radius_m: 1.8}}
  - {name: t43, cylinder: {center_xy_m: [10, 5], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c43, sphere: {center_m: [10, 5, 5], radius_m: 1.8}}
  - {name: t44, cylinder: {center_xy_m: [10, 10], radius_m: 0.3, z_min_m: 0, z_max_m: 4}}
  - {name: c44, sphere: {center_m: [10, 10, 5], radius_m: 1.8}}
vehicles:
  - id: row
    start: {position_m: [-16, -2.5, 1.5], yaw_deg: 0}
    goal: {position_m: [16, -2.5, 1.5], yaw_deg: 0}
    priority: 1
  - id: diagonal
    start: {position_m: [-16, -16, 2], yaw_deg: 45}
    goal: {position_m: [16, 16, 2], yaw_deg: 45}
planner: {seed: 0}
outputs: {dir: out/grove}
