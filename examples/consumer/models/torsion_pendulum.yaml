description: >-
  A rod of mass m_r and length l hinged on the spin axis, a torsion spring kt
  at its pin and a tip mass m_t at its end; the shaft spins at Ω about the
  vertical. theta = the rod's angle from the downward vertical.
gravity: [0, 0, "-g"]
parameters:
  l: { value: 0.5, tolerance: 0.2%, unit: m, description: rod length }
  m_r: { value: 0.4, unit: kg, description: rod mass }
  m_t: { value: 1.0, tolerance: 1%, unit: kg, description: tip mass }
  kt: { value: 2.0, tolerance: 5%, unit: N m/rad, description: torsion spring stiffness }
  g: 9.81
bodies:
  shaft: { mass: 1.0 }
  rod:
    mass: m_r
    com: [0, 0, "-l/2"]
    inertia: ["m_r*l^2/12", "m_r*l^2/12", 0]
  tip: { mass: m_t }
joints:
  - { name: spin, type: revolute, parent: ground, child: shaft, axis: [0, 0, 1], driven: true }
  - { name: theta, type: revolute, parent: shaft, child: rod, axis: [0, -1, 0], initial: 1.0 }
  - { name: weld, type: fixed, parent: rod, child: tip, at: [0, 0, "-l"] }
forces:
  - { type: torsion_spring, joint: theta, stiffness: kt, free_angle: 0 }
