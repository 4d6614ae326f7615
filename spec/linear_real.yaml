# Linear system with real eigenvalues (paper, section 5): dx = -x, dy = -2y.
system:
  name: linear_real
  description: Stable node with eigenvalues -1 and -2.
  states: [x, y]
  dynamics:
    x: -x
    y: -2*y

sets:
  domain:
    box: {x: [-2, 2], y: [-2, 2]}
  init:
    box: {x: [0.5, 1], y: [-0.25, 0.25]}
  # A working region for closed mode: large enough to hold the reach set's
  # level set strictly inside.
  region:
    box: {x: [-1.25, 1.25], y: [-1.25, 1.25]}
  # An octagonal working region around the simulated trajectories
  # (bounds on x, y, x + y and x - y), bloated.
  hull:
    octagon:
      x: [-0.1, 1.1]
      y: [-0.35, 0.35]
      x + y: [-0.35, 1.35]
      x - y: [-0.35, 1.35]
  outside:
    complement: region
    within: domain

templates:
  quadratic:
    states: [x, y]
    degree: 2

problems:
  reach_closed:
    description: Invariant reach-set over-approximation for all time.
    domain: domain
    initial: init
    unsafe: outside
    working_region: region
    template: quadratic
    mode: closed
    horizon: 5
    simulation:
      samples: 32
      seed: 0
      bloat: {absolute: [0.05, 0.1, 0.2, 0.4]}
    certificates:
      # basis order: 1, x, y, x^2, x*y, y^2
      valid: [-1.1, 0, 0, 1, 0, 1]
      leaky: "x^2 + y^2 - 2"   # B <= 0 reaches the region's boundary
      too_small: "x^2 + y^2 - 0.5"   # misses part of the initial set
  reach_hull:
    description: Theorem 2 over the octagonal working region.
    domain: domain
    initial: init
    working_region: hull
    template: quadratic
    mode: working-region
    horizon: 5
    simulation:
      samples: 32
      seed: 0
      bloat: {absolute: [0.05, 0.1, 0.2, 0.4]}
    family:
      center: {x: [-1, 1], y: [-1, 1]}
      width: {x: [0.05, 0.5], y: [0.05, 0.5]}
    certificates:
      valid: "x^2 + y^2 - 1.1"
      too_small: "x^2 + y^2 - 0.5"
