# FOSSIL's barr_3 (Zhao et al., HSCC 2020): X0 and Xu are unions of a ball
# and two boxes, as FOSSIL publishes them.
system:
  name: barr_3
  states: [x, y]
  dynamics:
    x: y
    y: -x - y + x^3/3
sets:
  domain:
    box: {x: [-3, 2.5], y: [-2, 1]}
  init_ball:
    ball: {center: {x: 1.5, y: 0}, radius: 0.5}
  init_box_a:
    box: {x: [-1.8, -1.2], y: [-0.1, 0.1]}
  init_box_b:
    box: {x: [-1.4, -1.2], y: [-0.5, 0.1]}
  init:
    union: [init_ball, init_box_a, init_box_b]
  unsafe_ball:
    ball: {center: {x: -1, y: -1}, radius: 0.4}
  unsafe_box_a:
    box: {x: [0.4, 0.6], y: [0.1, 0.5]}
  unsafe_box_b:
    box: {x: [0.4, 0.8], y: [0.1, 0.3]}
  unsafe:
    union: [unsafe_ball, unsafe_box_a, unsafe_box_b]
templates:
  quadratic:
    degree: 2
  quartic:
    degree: 4
problems:
  fossil:
    description: FOSSIL's statement (flow condition on the domain).
    domain: domain
    initial: init
    unsafe: unsafe
    working_region: domain
    template: quartic
    mode: working-region
    horizon: 2
