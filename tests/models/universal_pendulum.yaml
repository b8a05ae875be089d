# A universal-joint recipe (docs/models.md): an arm hanging from a Hooke
# joint (two revolute joints through one point, a massless cross between
# them) at a distance e from the axis of a shaft spinning about Z. It swings
# outward in the radial plane, α = 0 and g tan β = Ω² (e + L sin β)
# (tests/recipes.rs).
description: >-
  Point mass on a massless arm of length L hanging from a universal joint
  at radius e on a spinning shaft.
gravity: [0, 0, "-g"]
parameters:
  m: { value: 0.3, unit: kg, description: bob mass }
  L: { value: 0.3, tolerance: 1%, unit: m, description: arm length }
  e: { value: 0.1, tolerance: 1%, unit: m, description: joint radius }
  g: { value: 9.81, unit: m/s^2, description: gravitational acceleration }
bodies:
  shaft: { mass: 1.0, inertia: [0.01, 0.01, 0.01] }
  cross: { mass: 0 }
  arm: { mass: m, com: [0, 0, "-L"] }
joints:
  - { name: spin, type: revolute, parent: ground, child: shaft, axis: [0, 0, 1], driven: true }
  - { name: alpha, type: revolute, parent: shaft, child: cross, at: ["e", 0, 0], axis: [1, 0, 0], initial: 0.05 }
  - { name: beta, type: revolute, parent: cross, child: arm, axis: [0, 1, 0], initial: -0.3 }
