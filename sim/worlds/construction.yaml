# Construction (paper 3.3.2): dense clutter, tight corridors, few feasible routes, two actors.
name: construction
size_m: [30.0, 30.0]
goal_area_m: [20.0, 20.0]
terrain:
  resolution_m: 1.0
  slope_deg: [0.0, 0.0]
  bumps_amplitude_m: 0.03
  bumps_wavelength_m: 5.0
  color: [0.62, 0.58, 0.50]
obstacles:
  - {kind: wall, count: 16, size_m: [4.0, 9.0], height_m: [2.0, 2.6], axis_aligned: true}
  - {kind: barrier, count: 10, size_m: [2.0, 4.0], height_m: [0.8, 1.0], axis_aligned: true}
  - {kind: debris, count: 18, size_m: [0.3, 0.9], height_m: [0.2, 0.6]}
  - {kind: stack, count: 10, size_m: [1.0, 1.8], height_m: [0.8, 1.8]}
pedestrians:
  count: 2
  routes: 2
  waypoints_per_route: 4
  route_style: loop
  speed_mps: [1.0, 1.3]
