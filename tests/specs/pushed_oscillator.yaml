# A damped oscillator pushed by an input known only by range: a
# disturbance that may vary in time (tests/guarantee.rs).
system:
  name: pushed_oscillator
  states: [x, y]
  inputs: [u]
  dynamics:
    x: y
    y: -x - 0.5*y + u
controllers:
  hold: {constant: [u]}
sets:
  domain: {box: {x: [-3, 3], y: [-3, 3]}}
  start: {box: {x: [0.9, 1.1], y: [-0.1, 0.1]}}
  danger: {box: {x: [-3, -1.2], y: [-3, 3]}}
templates:
  quadratic: {degree: 2}
problems:
  reach: {domain: domain, initial: start, unsafe: danger, template: quadratic, controller: hold, inputs: {u: [-0.1, 0.1]}, horizon: 10}
