# A badly scaled double pendulum: lengths in millimetre-sized numbers of
# metres (0.002 m and 0.8 m), masses from 1e-4 kg to 1e3 kg, and a stiff
# torsion spring, to test the solver's scaling.
gravity: [0, 0, "-g"]
parameters:
  L1: 0.002
  L2: 0.8
  m1: 0.0001
  m2: 1000.0
  kt: 50.0
  g: 9.81
bodies:
  shaft: { mass: 1000.0, inertia: [10.0, 10.0, 20.0] }
  bar1: { mass: m1, com: [0, 0, "-L1/2"], inertia: ["m1*L1^2/12", "m1*L1^2/12", 0] }
  bar2: { mass: m2, com: [0, 0, "-L2/2"], inertia: ["m2*L2^2/12", "m2*L2^2/12", 0] }
joints:
  - { name: spin, type: revolute, parent: ground, child: shaft, axis: [0, 0, 1], driven: true }
  - { name: theta1, type: revolute, parent: shaft, child: bar1, axis: [0, -1, 0], initial: 0.5 }
  - { name: pin2, type: revolute, parent: bar1, child: bar2, at: [0, 0, "-L1"], axis: [0, -1, 0], coordinate: theta2, displacement: "theta2 - theta1", initial: 0.7 }
forces:
  - { type: torsion_spring, joint: pin2, stiffness: kt }
