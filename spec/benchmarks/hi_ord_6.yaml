# FOSSIL's hi_ord_6: a linear chain of order 6, with the sets as FOSSIL
# publishes them: XD, X0 and Xu are balls (X0 around (1, ..., 1), Xu
# around (-2, ..., -2)). FOSSIL certifies it with an affine B.
system:
  name: hi_ord_6
  states: [x0, x1, x2, x3, x4, x5]
  dynamics:
    x0: x1
    x1: x2
    x2: x3
    x3: x4
    x4: x5
    x5: -800*x5 - 2273*x4 - 3980*x3 - 4180*x2 - 2400*x1 - 576*x0
sets:
  domain:
    ball: {center: {x0: 0, x1: 0, x2: 0, x3: 0, x4: 0, x5: 0}, radius: 2}
  init:
    ball: {center: {x0: 1, x1: 1, x2: 1, x3: 1, x4: 1, x5: 1}, radius: 0.5}
  unsafe:
    ball: {center: {x0: -2, x1: -2, x2: -2, x3: -2, x4: -2, x5: -2}, radius: 0.4}
templates:
  affine:
    degree: 1
  quadratic:
    degree: 2
problems:
  fossil:
    description: FOSSIL's statement (flow condition on the domain), an affine template.
    domain: domain
    initial: init
    unsafe: unsafe
    working_region: domain
    # As FOSSIL states it, X0 need not lie in XD (here it does not, wholly
    # or in part): X0 ⊆ Xb is decided and reported, not required, and the
    # guarantee covers the trajectories that start in XD.
    initial_in_region: optional
    template: affine
    mode: working-region
    horizon: 2
