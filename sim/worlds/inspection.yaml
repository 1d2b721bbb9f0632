# Inspection (paper 3.3.2): sloped terrain with industrial obstacles, three patrolling actors.
name: inspection
size_m: [30.0, 30.0]
goal_area_m: [20.0, 20.0]
terrain:
  resolution_m: 1.0
  slope_deg: [4.0, 2.0]
  bumps_amplitude_m: 0.12
  bumps_wavelength_m: 7.0
  color: [0.56, 0.53, 0.46]
obstacles:
  - {kind: tank, count: 4, size_m: [1.6, 3.0], height_m: [2.0, 3.5]}
  - {kind: pipe, count: 5, size_m: [3.0, 6.0], height_m: [0.3, 0.6]}
  - {kind: container, count: 4, size_m: [2.4, 4.0], height_m: [1.8, 2.6]}
  - {kind: rack, count: 3, size_m: [1.6, 2.6], height_m: [1.6, 2.2]}
pedestrians:
  count: 3
  routes: 3
  waypoints_per_route: 4
  route_style: loop
  speed_mps: [1.0, 1.3]
