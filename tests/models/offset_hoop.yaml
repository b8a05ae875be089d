# Bead on a hoop whose spin axis is offset from the hoop's vertical diameter
# by e: an imperfect pitchfork. The branch that starts at the bottom bends
# smoothly outwards; the other one is born at a fold (saddle-node).
gravity: [0, 0, "-g"]
parameters:
  R: 0.5
  e: 0.02
  m: 0.1
  g: 9.81
bodies:
  hoop: { mass: 1.0 }
  bead: { mass: m, com: [0, 0, "-R"] }
joints:
  - { name: spin, type: revolute, parent: ground, child: hoop, axis: [0, 0, 1], driven: true }
  - { name: theta, type: revolute, parent: hoop, child: bead, at: ["e", 0, 0], axis: [0, -1, 0], initial: -0.5 }
