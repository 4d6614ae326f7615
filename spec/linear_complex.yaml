# Linear system with complex eigenvalues (paper, section 5):
# dx = y, dy = -0.2x - 0.2y (a stable spiral).
system:
  name: linear_complex
  description: Stable focus; eigenvalues -0.1 ± 0.436i.
  states: [x, y]
  parameters:
    k: 0.2
  dynamics:
    x: y
    y: -k*x - k*y

sets:
  domain:
    box: {x: [-3, 3], y: [-3, 3]}
  init:
    box: {x: [0.4, 0.6], y: [-0.1, 0.1]}
  region:
    box: {x: [-1, 1], y: [-0.5, 0.5]}
  obstacle:
    box: {x: [0.8, 1], y: [0.2, 0.5]}

templates:
  quadratic:
    degree: 2

problems:
  reach:
    domain: domain
    initial: init
    unsafe: obstacle
    working_region: region
    template: quadratic
    mode: closed
    horizon: 30
    simulation:
      samples: 32
      seed: 0
      bloat: {absolute: [0.05, 0.1, 0.2, 0.4]}
    certificates:
      # V = x'Px with P = [[3.5, 2.5], [2.5, 15]] solves A'P + PA = -I,
      # so dV/dt = -(x^2 + y^2); the level 1.75 contains the initial box.
      valid: "3.5*x^2 + 5*x*y + 15*y^2 - 1.75"
      circle: "x^2 + y^2 - 0.5"   # not invariant: flow condition fails
      shrunk: [-1, 0, 0, 3.5, 5, 15]   # level too low: initial condition fails
  # The training family: initial boxes anywhere in [-1, 1]^2 (no obstacle;
  # random boxes of `reach` often really do run into its obstacle).
  sweep:
    domain: domain
    initial: init
    template: quadratic
    mode: closed
    horizon: 30
    simulation:
      samples: 32
      seed: 0
      bloat: {relative: [0.1, 0.25, 0.5, 1.0]}
    family:
      center: {x: [-1, 1], y: [-1, 1]}
      width: {x: [0.05, 0.4], y: [0.05, 0.4]}
