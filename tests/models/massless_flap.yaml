# A direction without mass (issue 23's hostile case): the radial slider of
# radial_slider.yaml beside a massless flap on a torsion spring. The flap's
# angle carries no mass, so the mass matrix is singular; the modal analysis
# condenses it statically (its spring holds it at its free angle) and the
# slider keeps ω² = k/m − Ω².
description: >-
  Slider of mass m on a spring along a rod spinning about Z, and a massless
  flap on the rod held by a torsion spring.
gravity: [0, 0, "-g"]
parameters:
  m: { value: 0.4, unit: kg, description: slider mass }
  k: { value: 250.0, unit: N/m, description: spring stiffness }
  r0: { value: 0.1, unit: m, description: spring free length }
  kt: { value: 2.0, unit: N*m/rad, description: flap spring stiffness }
  g: { value: 9.81, unit: m/s^2, description: gravitational acceleration }
bodies:
  rod: { mass: 1.0, inertia: [0.01, 0.01, 0.02] }
  slider: { mass: m }
  flap: { mass: 0 }
joints:
  - { name: spin, type: revolute, parent: ground, child: rod, axis: [0, 0, 1], driven: true }
  - { name: r, type: prismatic, parent: rod, child: slider, axis: [1, 0, 0], initial: 0.12 }
  - { name: flap, type: revolute, parent: rod, child: flap, axis: [1, 0, 0], initial: 0.1 }
points:
  O: { body: rod, at: [0, 0, 0] }
  S: { body: slider, at: [0, 0, 0] }
forces:
  - { name: spring, type: spring, between: [O, S], stiffness: k, free_length: r0 }
  - { type: torsion_spring, joint: flap, stiffness: kt }
