# FOSSIL's barr_1 (the Darboux system; Zhao et al., HSCC 2020), with the
# sets as FOSSIL publishes them (experiments/benchmarks/benchmarks_bc.py).
# Statement: B <= 0 on X0, B > 0 on Xu, the flow condition on the domain
# XD = [-2, 2]^2 (FOSSIL's "lie" set): working-region mode with Xb = XD.
system:
  name: barr_1
  states: [x, y]
  dynamics:
    x: y + 2*x*y
    y: -x + 2*x^2 - y^2
sets:
  domain:
    box: {x: [-2, 2], y: [-2, 2]}
  init:
    box: {x: [0, 1], y: [1, 2]}
  below_parabola:
    where: "x + y^2 <= 0"
  unsafe:
    intersection: [below_parabola, domain]
templates:
  quadratic:
    degree: 2
  quartic:
    degree: 4
problems:
  fossil:
    description: FOSSIL's statement, quadratic template.
    domain: domain
    initial: init
    unsafe: unsafe
    working_region: domain
    template: quadratic
    mode: working-region
    horizon: 2
  fossil_quartic:
    description: FOSSIL's statement, quartic template.
    domain: domain
    initial: init
    unsafe: unsafe
    working_region: domain
    template: quartic
    mode: working-region
    horizon: 2
