# A cylindrical-joint recipe with both kinds of load (docs/models.md): a
# collar slides along and turns about a horizontal rod carried by a shaft
# spinning about Z, through a massless slider. A spring from the axis holds
# it, a preload F0 pushes it outward, and a thrust T along the spin axis
# (downward) acts on its eccentric centre of mass. Closed forms
# (tests/recipes.rs): x = (k x0 + F0)/(k − m Ω²) with φ = 0, which loses
# stability at Ω_c = sqrt((m g + T)/(m c)).
description: >-
  Eccentric collar on a cylindrical joint (a prismatic and a revolute joint
  about the rod) with a spring, a preload on its travel and an axial thrust.
gravity: [0, 0, "-g"]
parameters:
  m: { value: 0.2, unit: kg, description: collar mass }
  c: { value: 0.05, unit: m, description: eccentricity of the collar's centre of mass }
  k: { value: 200.0, tolerance: 1%, unit: N/m, description: spring stiffness }
  x0: { value: 0.1, unit: m, description: spring free length }
  F0: { value: 3.0, tolerance: 5%, unit: N, description: preload on the travel }
  T: { value: 1.5, tolerance: 5%, unit: N, description: axial thrust on the collar (downward) }
  g: { value: 9.81, unit: m/s^2, description: gravitational acceleration }
bodies:
  shaft: { mass: 1.0, inertia: [0.01, 0.01, 0.01] }
  slider: { mass: 0 }
  collar: { mass: m, com: [0, 0, "-c"], inertia: [1e-4, 1e-4, 1e-4] }
joints:
  - { name: spin, type: revolute, parent: ground, child: shaft, axis: [0, 0, 1], driven: true }
  - { name: x, type: prismatic, parent: shaft, child: slider, axis: [1, 0, 0], initial: 0.12 }
  - { name: phi, type: revolute, parent: slider, child: collar, axis: [1, 0, 0], initial: 0.1 }
points:
  O: { body: shaft, at: [0, 0, 0] }
  S: { body: slider, at: [0, 0, 0] }
  G: { body: collar, at: [0, 0, "-c"] }
forces:
  - { name: spring, type: spring, between: [O, S], stiffness: k, free_length: x0 }
  - { name: preload, type: joint_load, joint: x, value: F0 }
  - { name: thrust, type: point_force, point: G, force: [0, 0, "-T"] }
