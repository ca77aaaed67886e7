# Urban canyon: two rows of office blocks along a street, exported without bottom faces (as GIS extrusions often
# are); vehicles fly down the street and across it through the gaps between blocks, below the roofs.
version: 1
site:
  name: urban-canyon
  origin: {latitude_deg: 46.6167, longitude_deg: 14.2650, altitude_amsl_m: 446.0}
  bounds: {min_enu_m: [-45, -25, 0], max_enu_m: [45, 25, 30]}
obstacles:
  - {name: north-a, mesh: {file: meshes/block_open.stl, position_m: [-30, 12, 0]}}
  - {name: north-b, mesh: {file: meshes/block_open.stl, position_m: [-10, 12, 0]}}
  - {name: north-c, mesh: {file: meshes/block_open.stl, position_m: [10, 12, 0]}}
  - {name: north-d, mesh: {file: meshes/block_open.stl, position_m: [30, 12, 0]}}
  - {name: south-a, mesh: {file: meshes/block_open.stl, position_m: [-30, -12, 0]}}
  - {name: south-b, mesh: {file: meshes/block_open.stl, position_m: [-10, -12, 0]}}
  - {name: south-c, mesh: {file: meshes/block_open.stl, position_m: [10, -12, 0]}}
  - {name: south-d, mesh: {file: meshes/block_open.stl, position_m: [30, -12, 0]}}
vehicles:
  - id: street
    start: {position_m: [-42, 0, 6], yaw_deg: 0}
    goal: {position_m: [42, 1, 6], yaw_deg: 0}
    priority: 2
  - id: crossing
    start: {position_m: [-20, -22, 5], yaw_deg: 90}
    goal: {position_m: [20, 22, 8], yaw_deg: 90}
    priority: 1
  - id: return
    start: {position_m: [42, -3, 10], yaw_deg: 180}
    goal: {position_m: [-42, -2, 10], yaw_deg: 180}
  - id: gap
    start: {position_m: [0, -22, 4], yaw_deg: 90}
    goal: {position_m: [-20, 22, 4], yaw_deg: 135}
planner: {seed: 0}
deconfliction: {separation_margin_m: 0.5, max_rounds: 3}
outputs: {dir: out/urban-canyon}
