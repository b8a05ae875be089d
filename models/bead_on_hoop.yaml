# A bead sliding without friction on a hoop that spins about its vertical
# diameter: the textbook pitchfork. Above Ω_c = sqrt(g/R) the bead leaves the
# bottom and settles where cos θ = g/(R Ω²).
description: >-
  Bead of mass m on a hoop of radius R spinning about its vertical diameter;
  θ is the bead's angle from the bottom of the hoop.
gravity: [0, 0, "-g"]
parameters:
  R: { value: 0.5, tolerance: 1%, unit: m, description: hoop radius }
  m: { value: 0.1, unit: kg, description: bead mass }
  g: { value: 9.81, unit: m/s^2, description: gravitational acceleration }
bodies:
  hoop: { mass: 1.0, inertia: [0.125, 0.125, 0.25] }
  bead: { mass: m, com: [0, 0, "-R"] }
joints:
  - { name: spin, type: revolute, parent: ground, child: hoop, axis: [0, 0, 1], driven: true }
  # The bead rides on a massless arm pivoting at the hoop's centre.
  - { name: theta, type: revolute, parent: hoop, child: bead, axis: [0, -1, 0], initial: 0.8 }
outputs:
  normal: { value: "fz(theta)", unit: N, description: "normal force of the hoop on the bead, towards the hoop's centre" }
  x_bead: { value: "x(bead)", unit: m, description: "signed running radius of the bead (its X coordinate in the hoop's plane; radius(bead) has no derivative at the bottom)" }
