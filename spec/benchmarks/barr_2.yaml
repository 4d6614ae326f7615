# FOSSIL's barr_2 (Zhao et al., HSCC 2020): transcendental dynamics, the
# sets as FOSSIL 2.0 states them (a ball X0 and a ball Xu in [-2, 2]^2).
system:
  name: barr_2
  states: [x, y]
  dynamics:
    x: exp(-x) + y - 1
    y: -sin(x)^2
sets:
  domain:
    box: {x: [-2, 2], y: [-2, 2]}
  init:
    ball: {center: {x: -0.5, y: 0.5}, radius: 0.4}
  unsafe:
    ball: {center: {x: 0.7, y: -0.7}, radius: 0.3}
templates:
  quadratic:
    degree: 2
problems:
  fossil:
    description: FOSSIL's statement (flow condition on the domain).
    domain: domain
    initial: init
    unsafe: unsafe
    working_region: domain
    template: quadratic
    mode: working-region
    horizon: 2
