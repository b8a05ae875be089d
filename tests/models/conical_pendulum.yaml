# The conical pendulum of issue 22's closed forms: a point mass m on a
# massless rod L pinned on the spin axis, gravity along it. Above
# Ω_c = sqrt(g/L) the bob settles where cos θ = g/(L Ω²); the rod's
# tension is m L Ω² there (independent of θ) and m g at rest.
description: >-
  Point mass on a massless rod pinned on a vertical spin axis; θ is the
  rod's angle from the downward vertical.
gravity: [0, 0, "-g"]
parameters:
  L: { value: 0.5, tolerance: 1%, unit: m, description: rod length }
  m: { value: 0.3, tolerance: 2%, unit: kg, description: bob mass }
  g: { value: 9.81, unit: m/s^2, description: gravitational acceleration }
bodies:
  shaft: { mass: 1.0, inertia: [0.01, 0.01, 0.02] }
  bob: { mass: m, com: [0, 0, "-L"] }
joints:
  - { name: spin, type: revolute, parent: ground, child: shaft, axis: [0, 0, 1], driven: true }
  - { name: theta, type: revolute, parent: shaft, child: bob, axis: [0, -1, 0], initial: 0.8 }
points:
  pivot: { body: shaft, at: [0, 0, 0] }
outputs:
  radius: { value: "radius(bob)", unit: m, description: running radius of the bob }
  tension: { value: "fz(theta)", unit: N, description: pull of the pin on the rod along it }
  across: { value: "fx(theta)", unit: N, description: pin force across the rod in its plane }
  along_pin: { value: "fy(theta)", unit: N, description: pin force along the pin axis }
  moment_x: { value: "mx(theta)", unit: N*m }
  moment_pin: { value: "my(theta)", unit: N*m, description: moment about the pin axis (a free joint carries none) }
  moment_z: { value: "mz(theta)", unit: N*m }
  height: { value: "z(bob)", unit: m, description: height of the bob above the pivot }
  rod: { value: "distance(bob, pivot)", unit: m }
  speed: { value: "speed(bob)", unit: m/s }
  accel: { value: "accel(bob)", unit: m/s^2, description: centripetal acceleration }
  ax_bob: { value: "ax(bob)", unit: m/s^2 }
  vy_bob: { value: "vy(bob)", unit: m/s }
  spare: { value: "tension/(m*L*omega^2) - 1", description: zero on the branch above the critical speed }
