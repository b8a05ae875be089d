# A symmetric top (a gyroscope rotor on a pivot) under steady precession:
# the pivot frame turns about the vertical at the precession rate Ω, the
# rotor spins about its own axis at the constant rate s relative to its
# housing, and the tilt θ of the axis from the upward vertical settles where
#   m g l = Ω (C (s + Ω cos θ) − A Ω cos θ),
# A = A0 + m l² the transverse inertia about the pivot, C the axial one
# (tests/gyroscope.rs derives it). Two prescribed rates: Ω and s.
description: >-
  Gyroscope: a disc rotor of mass m and radius r at distance l from a pivot,
  spinning at s relative to its housing, the housing tilting by θ in a frame
  that precesses about the vertical Y axis at Ω. Frame and housing are
  massless.
gravity: [0, "-g", 0]
parameters:
  m: { value: 0.5, tolerance: 1%, unit: kg, description: rotor mass }
  r: { value: 0.04, tolerance: 0.5%, unit: m, description: rotor radius }
  l: { value: 0.05, tolerance: 1%, unit: m, description: pivot to rotor centre }
  s: { value: 50.0, tolerance: 2%, unit: rad/s, description: rotor spin rate relative to the housing }
  g: { value: 9.81, unit: m/s^2, description: gravitational acceleration }
bodies:
  frame: { mass: 0 }
  housing: { mass: 0 }
  rotor: { mass: m, com: [0, "l", 0], inertia: ["m*r^2/4", "m*r^2/2", "m*r^2/4"] }
joints:
  - { name: precess, type: revolute, parent: ground, child: frame, axis: [0, 1, 0], driven: true }
  # Tilt of the rotor axis (the housing's Y axis) from the upward vertical.
  - { name: theta, type: revolute, parent: frame, child: housing, axis: [0, 0, 1], initial: 1.5 }
  - { name: rotor_spin, type: revolute, parent: housing, child: rotor, axis: [0, 1, 0], rate: s }
outputs:
  pivot_radial: { value: "fx(theta)", unit: N, description: force of the pivot on housing and rotor along the housing's X axis }
  pivot_axial: { value: "fy(theta)", unit: N, description: force of the pivot on housing and rotor along the rotor axis }
  bearing_x: { value: "mx(rotor_spin)", unit: N*m, description: moment of the housing's bearing on the rotor about the housing's X axis }
  bearing_z: { value: "mz(rotor_spin)", unit: N*m, description: moment of the housing's bearing on the rotor about the tilt axis }
  bearing_axial: { value: "fy(rotor_spin)", unit: N, description: "force of the housing's bearing on the rotor along its axis (the pivot's, through a massless housing)" }
