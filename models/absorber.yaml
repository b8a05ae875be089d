# A centrifugal pendulum vibration absorber: a pendulum of length l pivoted
# at radius R on a rotor that spins at Ω, swinging in the plane of
# rotation. Gravity is along the spin axis and does not act in that plane.
# About the radial state φ = 0 the pendulum swings at ω = Ω √(R/l): its
# tuning order n = ω/Ω = √(R/l) does not depend on the speed, which is what
# makes it cancel a torque ripple of order n at every speed. Manufacturing
# tolerances on R and l mistune it: ∂n/∂l = −n/(2l), ∂n/∂R = n/(2R).
description: >-
  Centrifugal pendulum absorber: a bob of mass m on a pendulum of length l,
  pivoted at radius R on a rotor spinning at Ω and swinging in the rotor's
  plane; φ is the pendulum's angle from the radial direction.
gravity: [0, 0, "-g"]
parameters:
  R: { value: 0.08, tolerance: 0.2%, unit: m, description: radius of the pendulum's pivot on the rotor }
  l: { value: 0.02, tolerance: 1%, unit: m, description: "pendulum length from the pivot to the bob centre" }
  m: { value: 0.05, unit: kg, description: bob mass }
  g: { value: 9.81, unit: m/s^2, description: gravitational acceleration }
bodies:
  rotor: { mass: 2.0, inertia: [0.004, 0.004, 0.008] }
  # A point bob: the tuning order is √(R/l) exactly.
  bob: { mass: m, com: ["l", 0, 0] }
joints:
  - { name: spin, type: revolute, parent: ground, child: rotor, axis: [0, 0, 1], driven: true }
  - { name: phi, type: revolute, parent: rotor, child: bob, at: ["R", 0, 0], axis: [0, 0, 1], initial: 0.1 }
points:
  bob_centre: { body: bob, at: [0, 0, 0] }
outputs:
  r_bob: { value: "radius(bob_centre)", unit: m, description: running radius of the bob }
  pivot_pull: { value: "fx(phi)", unit: N, description: "force of the pivot on the pendulum along the pendulum, outward (minus the centripetal pull)" }
