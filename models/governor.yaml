# Reference mechanism B (SPEC §5): the mechanical speed governor.
description: >-
  Spindle driven about the vertical Y axis at Ω; two pendulums with point masses
  hinged at O1, each linked to a collar that slides on the spindle against a
  linear spring. Two closed loops cut at the links, so the KKT system is 5 × 5.
gravity: [0, "-g", 0]
parameters:
  L: { value: 0.16, unit: m, description: pendulum length |O1 O2| }
  a: { value: 0.08, tolerance: 3%, unit: m, description: link attachment distance on the pendulums }
  ell: { value: 0.1092, unit: m, description: link length }
  k: { value: 1000.0, tolerance: 0.3%, unit: N/m, description: spring stiffness }
  l0: { value: 0.15, unit: m, description: spring free length }
  m_ball: { value: 1.0, tolerance: 3%, unit: kg, description: mass of each ball (both together) }
  m_collar: { value: 1.0, unit: kg, description: collar mass }
  g: { value: 9.81, unit: m/s^2, description: gravitational acceleration }
bodies:
  spindle: { mass: 200.0, inertia: [25.0, 50.0, 25.0] }
  pendulum2: { mass: m_ball, com: [0, "-L", 0], inertia: [0.00036, 0.00036, 0.00036] }
  pendulum3: { mass: m_ball, com: [0, "-L", 0], inertia: [0.00036, 0.00036, 0.00036] }
  collar: { mass: m_collar, inertia: [0.0004, 0.00045, 0.0004] }
joints:
  - { name: spin, type: revolute, parent: ground, child: spindle, at: [0, 0.2, 0], axis: [0, 1, 0], driven: true }
  # d: distance from O1 down to the collar centre O4.
  - { name: d, type: prismatic, parent: spindle, child: collar, axis: [0, -1, 0], initial: 0.15 }
  # Pendulum angles from the downward vertical, mirrored about the spindle.
  - { name: theta2, type: revolute, parent: spindle, child: pendulum2, axis: [0, 0, 1], initial: 0.7854 }
  - { name: theta3, type: revolute, parent: spindle, child: pendulum3, axis: [0, 0, -1], initial: 0.7854 }
points:
  O1: { body: spindle, at: [0, 0, 0] }
  O4: { body: collar, at: [0, 0, 0] }
  P: { body: pendulum2, at: [0, "-a", 0] }
  Q: { body: pendulum3, at: [0, "-a", 0] }
constraints:
  - { name: link2, type: distance, between: [P, O4], length: ell }
  - { name: link3, type: distance, between: [Q, O4], length: ell }
forces:
  - { name: spring, type: spring, between: [O1, O4], stiffness: k, free_length: l0 }
outputs:
  r_ball: { value: "radius(pendulum2)", unit: m, description: running radius of each ball (its distance from the spindle axis), spec: 0.5e-3 }
  f_spring: { value: "force(spring)", unit: N, description: spring tension (negative in compression) }
  f_link: { value: "force(link2)", unit: N, description: tension in each link }
  pivot_along: { value: "fy(theta2)", unit: N, description: "force of the pivot O1 on pendulum 2 along the arm, towards the pivot" }
  pivot_across: { value: "fx(theta2)", unit: N, description: "force of the pivot O1 on pendulum 2 across the arm, in its plane" }
