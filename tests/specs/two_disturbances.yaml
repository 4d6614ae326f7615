# Three states under two held inputs known only by range, which may
# vary in time (tests/guarantee.rs).
system:
  name: two_disturbances
  states: [x, y, z]
  inputs: [a, b]
  dynamics:
    x: -x + y + a
    y: -y + x*z
    z: -2*z - x*y + b
controllers:
  hold: {constant: [a, b]}
sets:
  domain: {box: {x: [-3, 3], y: [-3, 3], z: [-3, 3]}}
  start: {ball: {center: {x: 0.5, y: 0, z: 0}, radius: 0.1}}
  danger: {halfspace: {normal: {x: -1, y: -1}, bound: -2}}
templates:
  quadratic: {degree: 2}
problems:
  reach:
    domain: domain
    initial: start
    unsafe: danger
    template: quadratic
    controller: hold
    inputs: {a: [-0.2, 0.2], b: [0, 0.3]}
    horizon: 10
