# A PID loop on a mass known only to lie in [0.8, 1.2]: linear in the
# states, with the mass in a denominator. It settles to the origin for
# every mass, with an overshoot to z = -0.48 (the unsafe set starts at
# z = -0.8).
system:
  name: pid_mass_range
  states: [z, w, e]
  inputs: [m]
  dynamics:
    z: w
    w: (-2*z - 3*w - e)/m
    e: z
controllers:
  hold: {constant: [m]}
sets:
  domain: {box: {z: [-3, 3], w: [-3, 3], e: [-3, 3]}}
  start: {box: {z: [0.9, 1.1], w: [-0.1, 0.1], e: [-0.1, 0.1]}}
  danger: {box: {z: [-3, -0.8]}}
templates:
  quadratic: {degree: 2}
problems:
  reach:
    domain: domain
    initial: start
    unsafe: danger
    template: quadratic
    controller: hold
    inputs: {m: [0.8, 1.2]}
    horizon: 15
