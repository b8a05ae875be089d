# Reference mechanism A (SPEC §4): the spatially rotating double pendulum.
description: >-
  Two uniform thin bars hanging from a vertical shaft that spins at Ω; the bars
  stay in the rotating vertical plane of the shaft. q = absolute bar angles from
  the downward vertical.
gravity: [0, 0, "-g"]
parameters:
  L1: { value: 1.0, tolerance: 0.3%, unit: m, description: length of bar 1 }
  L2: { value: 1.0, unit: m, description: length of bar 2 }
  m1: { value: 3.0, unit: kg, description: mass of bar 1 }
  m2: { value: 3.0, unit: kg, description: mass of bar 2 }
  g: { value: 9.81, unit: m/s^2, description: gravitational acceleration }
bodies:
  shaft: { mass: 1.0 }
  bar1:
    mass: m1
    com: [0, 0, "-L1/2"]
    inertia: ["m1*L1^2/12", "m1*L1^2/12", 0]
  bar2:
    mass: m2
    com: [0, 0, "-L2/2"]
    inertia: ["m2*L2^2/12", "m2*L2^2/12", 0]
joints:
  - { name: spin, type: revolute, parent: ground, child: shaft, axis: [0, 0, 1], driven: true }
  # Pin axes are horizontal and normal to the bars' plane (x-z of the shaft).
  - name: theta1
    type: revolute
    parent: shaft
    child: bar1
    axis: [0, -1, 0]
    initial: 1.0
  - name: pin2
    type: revolute
    parent: bar1
    child: bar2
    at: [0, 0, "-L1"]
    axis: [0, -1, 0]
    coordinate: theta2
    # The pin turns by the relative angle; the model's coordinate is absolute.
    displacement: "theta2 - theta1"
    initial: 1.2
points:
  tip: { body: bar2, at: [0, 0, "-L2"] }
outputs:
  x_tip: { value: "x(tip)", unit: m, description: "signed running radius of the tip of bar 2 (smooth through the axis, where radius(tip) is not)" }
  pin_along: { value: "fz(theta1)", unit: N, description: "force of the top pin on bar 1 along the bar, towards the pin" }
  pin_across: { value: "fx(theta1)", unit: N, description: "force of the top pin on bar 1 across the bar, in the bars' plane" }
