# Island (paper 3.3.2): uneven terrain, a few large rocks, three actors whose patrols cross the
# goal area, so close encounters are frequent.
name: island
size_m: [30.0, 30.0]
goal_area_m: [20.0, 20.0]
terrain:
  resolution_m: 1.0
  slope_deg: [0.0, 0.0]
  bumps_amplitude_m: 0.3
  bumps_wavelength_m: 10.0
  color: [0.60, 0.56, 0.38]
obstacles:
  - {kind: rock, count: 6, size_m: [1.5, 3.5], height_m: [0.8, 2.0]}
pedestrians:
  count: 3
  routes: 3
  waypoints_per_route: 4
  route_style: cross
  speed_mps: [1.0, 1.3]
