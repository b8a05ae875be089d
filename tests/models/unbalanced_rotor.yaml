# A rotor driven at Ω about a vertical axis at radius R on an arm that does
# not spin: the arm pivots freely about the vertical at the origin, held by a
# torsion spring. The rotor's centre of mass sits e off its axis, and it has
# a product of inertia Ixz. The only driven joint lies inside the arm's
# subtree, so the arm pivot's reaction holds the rotating unbalance: in the
# arm's frame at the reference instant, (−m e Ω², 0, m g) and the moment
# (−Ω² Iyz, −(R + e) m g + Ω² Ixz, 0) (tests/suite/outputs.rs).
description: An unbalanced rotor on a free arm (reactions with the driven joint inside the subtree).
gravity: [0, 0, "-g"]
parameters:
  m: { value: 0.5, unit: kg }
  e: { value: 0.01, unit: m }
  R: { value: 0.2, unit: m }
  k: { value: 50.0, unit: N*m/rad }
  g: 9.81
bodies:
  arm: { mass: 0 }
  rotor: { mass: m, com: ["e", 0, 0], inertia: [0.001, 0.0012, 0.002, 0, 0.0005, 0] }
joints:
  - { name: theta, type: revolute, parent: ground, child: arm, axis: [0, 0, 1], initial: 0.3 }
  - { name: spin, type: revolute, parent: arm, child: rotor, at: ["R", 0, 0], axis: [0, 0, 1], driven: true }
forces:
  - { type: torsion_spring, joint: theta, stiffness: k, free_angle: 0.3 }
outputs:
  fx_arm: "fx(theta)"
  fy_arm: "fy(theta)"
  fz_arm: "fz(theta)"
  mx_arm: "mx(theta)"
  my_arm: "my(theta)"
  mz_arm: "mz(theta)"
