# The offset hoop at its nominal design, spin axis through the hoop's
# centre (e = 0), with an absolute tolerance on the offset: a parameter
# whose nominal is zero, for the checks that must move it (verify, golden
# values) and for sensitivities at a perfect pitchfork's symmetric state.
gravity: [0, 0, "-g"]
parameters:
  R: 0.5
  e: { value: 0.0, tolerance: 0.002, unit: m, description: offset of the spin axis from the hoop's centre }
  m: 0.1
  g: 9.81
bodies:
  hoop: { mass: 1.0 }
  bead: { mass: m, com: [0, 0, "-R"] }
joints:
  - { name: spin, type: revolute, parent: ground, child: hoop, axis: [0, 0, 1], driven: true }
  - { name: theta, type: revolute, parent: hoop, child: bead, at: ["e", 0, 0], axis: [0, -1, 0], initial: 0.8 }
