# A bistable field: trajectories from X0 settle at the origin, and those
# past x = 1 escape. A closed-mode invariant on the declared domain must
# hold the origin and leave out the rest points (±1, 0), which no SOS
# identity with one constant decay rate can (tests/sos.rs and the SOS
# learner's unit tests).
system:
  name: bistable
  states: [x, y]
  dynamics:
    x: -x + x^3
    y: -y
sets:
  domain:
    box: {x: [-2, 2], y: [-2, 2]}
  init:
    box: {x: [-0.3, 0.3], y: [-0.3, 0.3]}
  unsafe:
    box: {x: [1.5, 2], y: [-2, 2]}
templates:
  quadratic:
    degree: 2
problems:
  p:
    domain: domain
    initial: init
    unsafe: unsafe
    working_region: domain
    template: quadratic
    mode: closed
    horizon: 10
