# Dense grove: 60-odd trunks (0.25-0.5 m radius) on a jittered 3.6 m grid, canopy above the flight volume;
# four vehicles cross it at low altitude. Generated once (numpy seed 5) by the flown benchmark's author.
version: 1
site:
  name: grove
  origin: {latitude_deg: 46.95, longitude_deg: 7.44, altitude_amsl_m: 540.0}
  bounds:
    min_enu_m: [-22, -22, 0]
    max_enu_m: [22, 22, 7]
obstacles:
- name: tree00
  cylinder:
    center_xy_m: [-13.91, -13.91]
    radius_m: 0.38
    z_min_m: 0
    z_max_m: 9
- name: tree01
  cylinder:
    center_xy_m: [-14.74, -11.51]
    radius_m: 0.35
    z_min_m: 0
    z_max_m: 9
- name: tree02
  cylinder:
    center_xy_m: [-14.55, -7.93]
    radius_m: 0.26
    z_min_m: 0
    z_max_m: 9
- name: tree03
  cylinder:
    center_xy_m: [-13.6, -3.36]
    radius_m: 0.31
    z_min_m: 0
    z_max_m: 9
- name: tree04
  cylinder:
    center_xy_m: [-14.5, 0.76]
    radius_m: 0.47
    z_min_m: 0
    z_max_m: 9
- name: tree05
  cylinder:
    center_xy_m: [-13.85, 3.43]
    radius_m: 0.37
    z_min_m: 0
    z_max_m: 9
- name: tree06
  cylinder:
    center_xy_m: [-14.12, 6.5]
    radius_m: 0.39
    z_min_m: 0
    z_max_m: 9
- name: tree07
  cylinder:
    center_xy_m: [-14.77, 11.41]
    radius_m: 0.27
    z_min_m: 0
    z_max_m: 9
- name: tree08
  cylinder:
    center_xy_m: [-14.11, 14.99]
    radius_m: 0.31
    z_min_m: 0
    z_max_m: 9
- name: tree09
  cylinder:
    center_xy_m: [-10.17, -13.8]
    radius_m: 0.25
    z_min_m: 0
    z_max_m: 9
- name: tree10
  cylinder:
    center_xy_m: [-10.47, -11.6]
    radius_m: 0.38
    z_min_m: 0
    z_max_m: 9
- name: tree11
  cylinder:
    center_xy_m: [-10.9, -7.67]
    radius_m: 0.33
    z_min_m: 0
    z_max_m: 9
- name: tree12
  cylinder:
    center_xy_m: [-10.31, -3.89]
    radius_m: 0.29
    z_min_m: 0
    z_max_m: 9
- name: tree13
  cylinder:
    center_xy_m: [-10.48, -0.08]
    radius_m: 0.45
    z_min_m: 0
    z_max_m: 9
- name: tree14
  cylinder:
    center_xy_m: [-11.22, 3.31]
    radius_m: 0.45
    z_min_m: 0
    z_max_m: 9
- name: tree15
  cylinder:
    center_xy_m: [-10.79, 7.21]
    radius_m: 0.31
    z_min_m: 0
    z_max_m: 9
- name: tree16
  cylinder:
    center_xy_m: [-11.58, 11.49]
    radius_m: 0.27
    z_min_m: 0
    z_max_m: 9
- name: tree17
  cylinder:
    center_xy_m: [-10.25, 14.19]
    radius_m: 0.49
    z_min_m: 0
    z_max_m: 9
- name: tree18
  cylinder:
    center_xy_m: [-7.36, -13.7]
    radius_m: 0.39
    z_min_m: 0
    z_max_m: 9
- name: tree19
  cylinder:
    center_xy_m: [-7.62, -10.41]
    radius_m: 0.42
    z_min_m: 0
    z_max_m: 9
- name: tree20
  cylinder:
    center_xy_m: [-6.91, -7.26]
    radius_m: 0.31
    z_min_m: 0
    z_max_m: 9
- name: tree21
  cylinder:
    center_xy_m: [-6.97, -4.23]
    radius_m: 0.42
    z_min_m: 0
    z_max_m: 9
- name: tree22
  cylinder:
    center_xy_m: [-6.98, -0.2]
    radius_m: 0.45
    z_min_m: 0
    z_max_m: 9
- name: tree23
  cylinder:
    center_xy_m: [-7.69, 3.42]
    radius_m: 0.45
    z_min_m: 0
    z_max_m: 9
- name: tree24
  cylinder:
    center_xy_m: [-7.39, 7.54]
    radius_m: 0.4
    z_min_m: 0
    z_max_m: 9
- name: tree25
  cylinder:
    center_xy_m: [-6.49, 11.59]
    radius_m: 0.43
    z_min_m: 0
    z_max_m: 9
- name: tree26
  cylinder:
    center_xy_m: [-6.71, 13.84]
    radius_m: 0.43
    z_min_m: 0
    z_max_m: 9
- name: tree27
  cylinder:
    center_xy_m: [-3.04, -14.56]
    radius_m: 0.39
    z_min_m: 0
    z_max_m: 9
- name: tree28
  cylinder:
    center_xy_m: [-3.63, -10.07]
    radius_m: 0.33
    z_min_m: 0
    z_max_m: 9
- name: tree29
  cylinder:
    center_xy_m: [-3.76, -8.0]
    radius_m: 0.36
    z_min_m: 0
    z_max_m: 9
- name: tree30
  cylinder:
    center_xy_m: [-3.39, -2.9]
    radius_m: 0.48
    z_min_m: 0
    z_max_m: 9
- name: tree31
  cylinder:
    center_xy_m: [-3.88, 0.78]
    radius_m: 0.3
    z_min_m: 0
    z_max_m: 9
- name: tree32
  cylinder:
    center_xy_m: [-3.08, 3.05]
    radius_m: 0.35
    z_min_m: 0
    z_max_m: 9
- name: tree33
  cylinder:
    center_xy_m: [-4.28, 7.77]
    radius_m: 0.46
    z_min_m: 0
    z_max_m: 9
- name: tree34
  cylinder:
    center_xy_m: [-4.18, 10.84]
    radius_m: 0.31
    z_min_m: 0
    z_max_m: 9
- name: tree35
  cylinder:
    center_xy_m: [-3.61, 14.49]
    radius_m: 0.28
    z_min_m: 0
    z_max_m: 9
- name: tree36
  cylinder:
    center_xy_m: [0.58, -14.75]
    radius_m: 0.36
    z_min_m: 0
    z_max_m: 9
- name: tree37
  cylinder:
    center_xy_m: [-0.71, -11.6]
    radius_m: 0.3
    z_min_m: 0
    z_max_m: 9
- name: tree38
  cylinder:
    center_xy_m: [-0.25, -6.52]
    radius_m: 0.47
    z_min_m: 0
    z_max_m: 9
- name: tree39
  cylinder:
    center_xy_m: [-0.03, -3.67]
    radius_m: 0.42
    z_min_m: 0
    z_max_m: 9
- name: tree40
  cylinder:
    center_xy_m: [0.57, -0.26]
    radius_m: 0.45
    z_min_m: 0
    z_max_m: 9
- name: tree41
  cylinder:
    center_xy_m: [-0.16, 3.75]
    radius_m: 0.43
    z_min_m: 0
    z_max_m: 9
- name: tree42
  cylinder:
    center_xy_m: [0.0, 7.51]
    radius_m: 0.42
    z_min_m: 0
    z_max_m: 9
- name: tree43
  cylinder:
    center_xy_m: [-0.79, 10.06]
    radius_m: 0.29
    z_min_m: 0
    z_max_m: 9
- name: tree44
  cylinder:
    center_xy_m: [-0.46, 13.93]
    radius_m: 0.26
    z_min_m: 0
    z_max_m: 9
- name: tree45
  cylinder:
    center_xy_m: [3.15, -14.24]
    radius_m: 0.47
    z_min_m: 0
    z_max_m: 9
- name: tree46
  cylinder:
    center_xy_m: [3.36, -11.01]
    radius_m: 0.35
    z_min_m: 0
    z_max_m: 9
- name: tree47
  cylinder:
    center_xy_m: [3.89, -6.74]
    radius_m: 0.49
    z_min_m: 0
    z_max_m: 9
- name: tree48
  cylinder:
    center_xy_m: [3.4, -3.27]
    radius_m: 0.34
    z_min_m: 0
    z_max_m: 9
- name: tree49
  cylinder:
    center_xy_m: [4.12, -0.43]
    radius_m: 0.47
    z_min_m: 0
    z_max_m: 9
- name: tree50
  cylinder:
    center_xy_m: [3.61, 3.96]
    radius_m: 0.38
    z_min_m: 0
    z_max_m: 9
- name: tree51
  cylinder:
    center_xy_m: [3.31, 7.19]
    radius_m: 0.26
    z_min_m: 0
    z_max_m: 9
- name: tree52
  cylinder:
    center_xy_m: [2.87, 10.85]
    radius_m: 0.37
    z_min_m: 0
    z_max_m: 9
- name: tree53
  cylinder:
    center_xy_m: [4.13, 13.63]
    radius_m: 0.39
    z_min_m: 0
    z_max_m: 9
- name: tree54
  cylinder:
    center_xy_m: [7.19, -14.24]
    radius_m: 0.43
    z_min_m: 0
    z_max_m: 9
- name: tree55
  cylinder:
    center_xy_m: [7.24, -10.7]
    radius_m: 0.37
    z_min_m: 0
    z_max_m: 9
- name: tree56
  cylinder:
    center_xy_m: [7.38, -7.6]
    radius_m: 0.39
    z_min_m: 0
    z_max_m: 9
- name: tree57
  cylinder:
    center_xy_m: [7.48, -4.09]
    radius_m: 0.5
    z_min_m: 0
    z_max_m: 9
- name: tree58
  cylinder:
    center_xy_m: [7.59, 0.73]
    radius_m: 0.32
    z_min_m: 0
    z_max_m: 9
- name: tree59
  cylinder:
    center_xy_m: [7.11, 3.22]
    radius_m: 0.26
    z_min_m: 0
    z_max_m: 9
- name: tree60
  cylinder:
    center_xy_m: [6.43, 6.79]
    radius_m: 0.47
    z_min_m: 0
    z_max_m: 9
- name: tree61
  cylinder:
    center_xy_m: [6.66, 11.1]
    radius_m: 0.31
    z_min_m: 0
    z_max_m: 9
- name: tree62
  cylinder:
    center_xy_m: [6.5, 13.91]
    radius_m: 0.42
    z_min_m: 0
    z_max_m: 9
- name: tree63
  cylinder:
    center_xy_m: [10.8, -14.32]
    radius_m: 0.36
    z_min_m: 0
    z_max_m: 9
- name: tree64
  cylinder:
    center_xy_m: [10.44, -10.82]
    radius_m: 0.48
    z_min_m: 0
    z_max_m: 9
- name: tree65
  cylinder:
    center_xy_m: [10.32, -6.83]
    radius_m: 0.31
    z_min_m: 0
    z_max_m: 9
- name: tree66
  cylinder:
    center_xy_m: [10.31, -3.88]
    radius_m: 0.27
    z_min_m: 0
    z_max_m: 9
- name: tree67
  cylinder:
    center_xy_m: [11.5, -0.22]
    radius_m: 0.29
    z_min_m: 0
    z_max_m: 9
- name: tree68
  cylinder:
    center_xy_m: [10.0, 2.9]
    radius_m: 0.3
    z_min_m: 0
    z_max_m: 9
- name: tree69
  cylinder:
    center_xy_m: [10.67, 7.36]
    radius_m: 0.5
    z_min_m: 0
    z_max_m: 9
- name: tree70
  cylinder:
    center_xy_m: [11.42, 10.39]
    radius_m: 0.4
    z_min_m: 0
    z_max_m: 9
- name: tree71
  cylinder:
    center_xy_m: [11.47, 13.76]
    radius_m: 0.46
    z_min_m: 0
    z_max_m: 9
- name: tree72
  cylinder:
    center_xy_m: [14.23, -13.95]
    radius_m: 0.33
    z_min_m: 0
    z_max_m: 9
- name: tree73
  cylinder:
    center_xy_m: [14.6, -10.79]
    radius_m: 0.28
    z_min_m: 0
    z_max_m: 9
- name: tree74
  cylinder:
    center_xy_m: [14.82, -6.68]
    radius_m: 0.37
    z_min_m: 0
    z_max_m: 9
- name: tree75
  cylinder:
    center_xy_m: [14.22, -2.88]
    radius_m: 0.34
    z_min_m: 0
    z_max_m: 9
- name: tree76
  cylinder:
    center_xy_m: [14.2, 3.38]
    radius_m: 0.26
    z_min_m: 0
    z_max_m: 9
- name: tree77
  cylinder:
    center_xy_m: [14.04, 6.77]
    radius_m: 0.27
    z_min_m: 0
    z_max_m: 9
- name: tree78
  cylinder:
    center_xy_m: [14.47, 10.71]
    radius_m: 0.26
    z_min_m: 0
    z_max_m: 9
vehicles:
- id: a
  start:
    position_m: [-20, -1.8, 3]
  goal:
    position_m: [20, 1.8, 3]
  fixed_altitude: true
  priority: 3
- id: b
  start:
    position_m: [1.8, -20, 3.5]
    yaw_deg: 90
  goal:
    position_m: [-1.8, 20, 3.5]
  fixed_altitude: true
  priority: 2
- id: c
  start:
    position_m: [20, -18, 4]
  goal:
    position_m: [-20, 18, 4]
  fixed_altitude: true
  priority: 1
- id: d
  start:
    position_m: [-19, 19, 2.5]
  goal:
    position_m: [19, -19, 2.5]
  fixed_altitude: true
planner: {particles: 32, iterations: 60, subproblems: 8, seed: 5, waypoints: 5}
deconfliction: {separation_margin_m: 0.5, max_rounds: 3}
