description: One-arm Porter governor (ball m on a massless arm L, massless link L to a sleeve M, spring k, free length l0, hinge to sleeve); theta from the downward vertical. Closed forms (N = (m + 2M) g + 2 k l0, D = m Omega^2 + 4k) cos(theta) = N/(L D), lift = 2L - 2N/D, Omega_c^2 = ((m + 2M) g - 2k (2L - l0))/(m L). From issue 19 (place, verify and the second-order sigma).
gravity: [0, 0, "-g"]
parameters:
  L: { value: 0.2, tolerance: 0.5%, unit: m }
  m: { value: 1.0, tolerance: 1%, unit: kg }
  M: { value: 2.0, tolerance: 1%, unit: kg }
  k: { value: 200.0, tolerance: 2%, unit: N/m }
  l0: { value: 0.3, tolerance: 0.5%, unit: m }
  g: { value: 9.81, unit: m/s^2 }
bodies:
  spindle: { mass: 1.0 }
  arm: { mass: m, com: [0, 0, "-L"] }
  sleeve: { mass: M }
joints:
  - { name: spin, type: revolute, parent: ground, child: spindle, axis: [0, 0, 1], driven: true }
  - { name: theta, type: revolute, parent: spindle, child: arm, axis: [0, -1, 0], initial: 0.6 }
  - { name: lift, type: prismatic, parent: spindle, child: sleeve, at: [0, 0, "-2*L"], axis: [0, 0, 1], initial: 0.05 }
points:
  ball: { body: arm, at: [0, 0, "-L"] }
  collar: { body: sleeve, at: [0, 0, 0] }
  hinge: { body: ground, at: [0, 0, 0] }
constraints:
  - { name: link, type: distance, between: [ball, collar], length: L }
forces:
  - { type: spring, between: [hinge, collar], stiffness: k, free_length: l0 }
