# Hard cases of the model-file checks, each a closed form: a bar whose
# centre of mass is written `-L/2 + sqrt(L-1)^2 - (L-1)` (it simplifies to
# -L/2, but is defined only for L >= 1, which becomes a condition of the
# parameter domain), a symmetric rotor turning at `sqrt(omega)` (defined
# for omega >= 0: the model's speed domain), and an asymmetric body on a
# driven joint at rate 0 (held still, so it need not be symmetric).
# With both rotors on the spin axis, the bar is the conical pendulum:
# cos(theta) = 3 g / (2 L omega^2) above omega_c = sqrt(3 g / (2 L)).
gravity: [0, 0, "-g"]
parameters:
  L: { value: 1.2, tolerance: 1%, unit: m }
  m: { value: 2.0, tolerance: 1%, unit: kg }
  g: { value: 9.81, unit: m/s^2 }
bodies:
  shaft: { mass: 1.0 }
  bar: { mass: m, com: [0, 0, "-L/2 + sqrt(L-1)^2 - (L-1)"], inertia: ["m*L^2/12", "m*L^2/12", 0] }
  rotor: { mass: 0.5, inertia: [0.01, 0.01, 0.02] }
  lump: { mass: 0.3, com: [0.1, 0.05, 0], inertia: [0.001, 0.002, 0.003] }
joints:
  - { name: spin, type: revolute, parent: ground, child: shaft, axis: [0, 0, 1], driven: true }
  - { name: theta, type: revolute, parent: shaft, child: bar, axis: [0, -1, 0], initial: 0.8 }
  - { name: rotor_spin, type: revolute, parent: shaft, child: rotor, at: [0, 0, 0.3], axis: [0, 0, 1], rate: "sqrt(omega)" }
  - { name: lump_hold, type: revolute, parent: shaft, child: lump, at: [0, 0, 0.5], axis: [1, 0, 0], rate: 0 }
