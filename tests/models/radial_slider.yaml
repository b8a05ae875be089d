# The radial slider of issue 22's closed forms: a mass m on a spring k of
# free length r0, sliding along a rod that spins in a horizontal plane.
# r* = k r0 / (k − m Ω²); the spring carries m Ω² r*; the rod's reaction
# on the slider is zero along the rod, zero across it in the plane of
# rotation and m g up the spin axis.
description: >-
  Slider of mass m on a horizontal rod spinning about the vertical Z axis,
  held by a spring of stiffness k and free length r0 from the axis.
gravity: [0, 0, "-g"]
parameters:
  m: { value: 0.4, tolerance: 2%, unit: kg, description: slider mass }
  k: { value: 250.0, tolerance: 1%, unit: N/m, description: spring stiffness }
  r0: { value: 0.1, tolerance: 0.5%, unit: m, description: spring free length }
  g: { value: 9.81, unit: m/s^2, description: gravitational acceleration }
bodies:
  rod: { mass: 1.0, inertia: [0.01, 0.01, 0.02] }
  slider: { mass: m, inertia: [1e-5, 1e-5, 1e-5] }
joints:
  - { name: spin, type: revolute, parent: ground, child: rod, axis: [0, 0, 1], driven: true }
  - { name: r, type: prismatic, parent: rod, child: slider, axis: [1, 0, 0], initial: 0.12 }
points:
  O: { body: rod, at: [0, 0, 0] }
  S: { body: slider, at: [0, 0, 0] }
forces:
  - { name: spring, type: spring, between: [O, S], stiffness: k, free_length: r0 }
outputs:
  radius: { value: "radius(slider)", unit: m }
  spring_force: { value: "force(spring)", unit: N, description: spring tension }
  spring_length: { value: "length(spring)", unit: m }
  along: { value: "fx(r)", unit: N, description: rod force on the slider along the rod }
  across: { value: "fy(r)", unit: N, description: "rod force across the rod, in the plane of rotation" }
  vertical: { value: "fz(r)", unit: N, description: rod force up the spin axis }
  speed: { value: "speed(slider)", unit: m/s }
  accel: { value: "accel(slider)", unit: m/s^2 }
  clearance: { value: "0.3 - radius - 0.02", unit: m, description: gap to a housing at 0.3 m for a slider of half-width 0.02 m }
