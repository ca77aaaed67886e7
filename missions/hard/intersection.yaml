# Intersection: four closed blocks around a crossroads; four vehicles enter from the four streets at once and
# leave by the opposite ones (deconfliction in the middle of the junction).
version: 1
site:
  name: intersection
  origin: {latitude_deg: 46.6167, longitude_deg: 14.2650, altitude_amsl_m: 446.0}
  bounds: {min_enu_m: [-40, -40, 0], max_enu_m: [40, 40, 25]}
obstacles:
  - {name: ne, box: {center_m: [22, 22, 9], size_m: [30, 30, 18]}}
  - {name: nw, box: {center_m: [-22, 22, 9], size_m: [30, 30, 18]}}
  - {name: se, box: {center_m: [22, -22, 9], size_m: [30, 30, 18]}}
  - {name: sw, box: {center_m: [-22, -22, 9], size_m: [30, 30, 18]}}
vehicles:
  - id: east
    start: {position_m: [-38, -2, 5], yaw_deg: 0}
    goal: {position_m: [38, -2, 5], yaw_deg: 0}
    priority: 3
  - id: west
    start: {position_m: [38, 2, 5], yaw_deg: 180}
    goal: {position_m: [-38, 2, 5], yaw_deg: 180}
    priority: 2
  - id: north
    start: {position_m: [2, -38, 5], yaw_deg: 90}
    goal: {position_m: [2, 38, 5], yaw_deg: 90}
    priority: 1
  - id: turn
    start: {position_m: [-2, 38, 6], yaw_deg: -90}
    goal: {position_m: [38, 2.5, 6], yaw_deg: 0, yaw_turn: counterclockwise}
planner: {seed: 0}
deconfliction: {separation_margin_m: 0.5, max_rounds: 3}
outputs: {dir: out/intersection}
