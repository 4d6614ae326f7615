# FOSSIL's barr_4, "obstacle avoidance" (Zhao et al., HSCC 2020): a vehicle
# at unit speed steered away from an obstacle at the origin, with the sets
# as FOSSIL publishes them (experiments/benchmarks/benchmarks_bc.py,
# obstacle_avoidance): the domain [-2, 2]^2 x [-1.57, 1.57], X0 a box below
# the obstacle, Xu the disc x^2 + y^2 <= 0.04 at every heading.
system:
  name: barr_4
  states: [x, y, phi]
  dynamics:
    x: sin(phi)
    y: cos(phi)
    phi: -sin(phi) + 3*(x*sin(phi) + y*cos(phi))/(0.5 + x^2 + y^2)
sets:
  domain:
    box: {x: [-2, 2], y: [-2, 2], phi: [-1.57, 1.57]}
  init:
    box: {x: [-0.1, 0.1], y: [-2, -1.8], phi: [-0.52, 0.52]}
  unsafe:
    where: "x^2 + y^2 <= 0.04"
templates:
  # FOSSIL's network for it (one hidden layer with linear, square and
  # cubic activations, `LIN_TO_CUBIC`) is a polynomial of degree 3.
  cubic:
    degree: 3
problems:
  fossil:
    description: FOSSIL's statement (flow condition on the domain).
    domain: domain
    initial: init
    unsafe: unsafe
    working_region: domain
    template: cubic
    mode: working-region
    horizon: 2
    certificates:
      # Found by `reachbc reach spec/benchmarks/barr_4.yaml --region
      # declared`, rounded to 3 digits: `reachbc verify
      # spec/benchmarks/barr_4.yaml -c cubic` proves it again.
      cubic: "0.359 + x - 0.134*y + 0.291*phi - 0.547*x^2 - 0.411*x*y - 0.649*phi*x - 0.921*y^2 - 0.972*phi*y + 0.409*phi^2 + 0.0898*x^3 - 0.312*y*x^2 - 0.19*phi*x^2 - 0.206*x*y^2 - 0.587*phi*x*y - 0.352*x*phi^2 - 0.271*y^3 - 0.43*phi*y^2 - 0.224*y*phi^2 + 0.153*phi^3"
