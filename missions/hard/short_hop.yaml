# Very short routes: a 2.6 m hop with a half turn on a large site, and a heavy airframe asked to do the same in
# the default time, which its rotor torques cannot (exit 1 naming t_max_s and the number it needs).
version: 1
site:
  name: short-hop
  origin: {latitude_deg: 46.6167, longitude_deg: 14.2650, altitude_amsl_m: 446.0}
  bounds: {min_enu_m: [-100, -55, 0], max_enu_m: [100, 55, 40]}
airframes:
  - {name: heavy, mass_kg: 0.8}
obstacles:
  - {name: kiosk, box: {center_m: [20, 6, 2], size_m: [3, 3, 4]}}
vehicles:
  - id: hop
    start: {position_m: [0, 0, 5], yaw_deg: 0}
    goal: {position_m: [2.6, 0, 5], yaw_deg: 180}
    t_max_s: 20
  - id: step
    start: {position_m: [18, 2, 1.5], yaw_deg: 90}
    goal: {position_m: [18.5, 2.2, 1.5], yaw_deg: 90}
  - id: heavy-turn
    airframe: heavy
    start: {position_m: [-10, -10, 5], yaw_deg: 0}
    goal: {position_m: [-7.4, -10, 5], yaw_deg: 180}
planner: {seed: 0}
outputs: {dir: out/short-hop}
