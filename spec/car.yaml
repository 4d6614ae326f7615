# Unicycle car (paper, section 5): dx = v cos(theta), dy = v sin(theta),
# dtheta = omega, with the paper's baseline controller toward (xr, yr).
system:
  name: car
  description: Kinematic car with speed v and turn rate omega as inputs.
  states: [x, y, theta]
  inputs: [v, omega]
  parameters:
    a1: 0.2
    a2: 3.54
    a3: 0.06
    xr: 10
    yr: 10
    # Speed gain of the planning controllers: the paper's a1 = 0.2 lies
    # outside its own training range v in [1.5, 10].
    a4: 1
    a7: 0.3
    # Turn gain and speed of the safe controller (its turn rate saturates
    # at the trained family's bound).
    a5: 2
    a6: 1
    vmin: 1
    # The point the safe controller steers away from (rebound online).
    xu: 0
    yu: 0
  dynamics:
    x: v*cos(theta)
    y: v*sin(theta)
    theta: omega

controllers:
  # The paper's baseline controller (written as in the paper, with atan2
  # for the reference heading).
  baseline:
    feedback:
      v: a1*(1 - exp(-a2*sqrt((x - xr)^2 + (y - yr)^2)))
      omega: a3*(atan2(yr - y, xr - x) - theta)
  # Inputs held constant over one planning step (T_r = 2).
  hold:
    constant: [v, omega]
  # The plan's base controller: the baseline law with gains a4 and a6 and
  # the heading error wrapped to (-pi, pi] (the angle from the heading to
  # the direction of the reference point).
  drive:
    feedback:
      v: vmin + a4*(1 - exp(-a7*sqrt((x - xr)^2 + (y - yr)^2)))
      omega: a6*atan2(cos(theta)*(yr - y) - sin(theta)*(xr - x), cos(theta)*(xr - x) + sin(theta)*(yr - y))
  # The paper's safe controller: the unsafe point (xu, yu) becomes the
  # target and the angular speed is complemented, steering away from it
  # (here at the lowest trained speed and the sharpest trained turn).
  evade:
    feedback:
      v: vmin
      omega: -a5*atan2(cos(theta)*(yu - y) - sin(theta)*(xu - x), cos(theta)*(xu - x) + sin(theta)*(yu - y))

sets:
  domain:
    box: {x: [-20, 20], y: [-20, 20], theta: [-1, 7.5]}
  start:
    box: {x: [-0.1, 0.1], y: [-0.1, 0.1], theta: [-0.05, 0.05]}
  step_region:
    octagon:
      x: [-0.3, 4.5]
      y: [-0.3, 0.3]
      theta: [-0.1, 0.2]
      x + y: [-0.5, 4.7]
      x - y: [-0.5, 4.7]
  behind:
    box: {x: [-1, -0.25], y: [-1, 1]}
  obstacle_a:
    box: {x: [3, 5], y: [4, 6]}
  obstacle_b:
    box: {x: [6, 8], y: [1, 3]}
  obstacles:
    union: [obstacle_a, obstacle_b]
  target:
    box: {x: [9.5, 10.5], y: [9.5, 10.5]}
  origin_box:
    box: {x: [-0.1, 0.1], y: [-0.1, 0.1], theta: [0.7, 0.9]}

templates:
  quadratic:
    states: [x, y, theta]
    degree: 2

problems:
  # One planning step with the inputs held at v = 2, omega = 0.05.
  step:
    controller: hold
    inputs: {v: 2, omega: 0.05}
    domain: domain
    initial: start
    unsafe: behind
    working_region: step_region
    template: quadratic
    horizon: 2
    simulation:
      samples: 32
      seed: 0
      bloat: {absolute: [0.02, 0.05, 0.1, 0.2]}
    certificates:
      # B = -x - 0.2 + 5 y^2: dB/dt = -2 cos(theta) + 20 y sin(theta) < 0
      # on the working region (|y| <= 0.3, |theta| <= 0.2).
      valid: "-x - 0.2 + 5*y^2"
      too_tight: "-x - 0.05 + 5*y^2"
  # The training family: centred initial boxes (shift invariance), held
  # inputs over the paper's domain v in [1.5, 10], omega in [0, 0.125],
  # heading in [0, 6.5]. Emitted queries quantify over these input ranges.
  sweep:
    controller: hold
    domain: domain
    initial: start
    template: quadratic
    horizon: 2
    simulation:
      samples: 32
      seed: 0
      bloat: {absolute: [0.02, 0.05, 0.1, 0.2]}
    family:
      center: {x: [0, 0], y: [0, 0], theta: [0, 6.5]}
      width: {x: [0.05, 0.5], y: [0.05, 0.5], theta: [0.01, 0.2]}
      inputs: {v: [1.5, 10], omega: [0, 0.125]}
  # One planning step of the plan below: held inputs over the planning
  # controllers' range (sharper turns than the paper's family, which cannot
  # steer around an obstacle seen one step ahead), sensing-sized boxes.
  plan_step:
    controller: hold
    domain: domain
    initial: start
    template: quadratic
    horizon: 2
    simulation:
      samples: 16
      seed: 0
      bloat: {absolute: [0.02, 0.05, 0.1, 0.2]}
    family:
      center: {x: [0, 0], y: [0, 0], theta: [0, 6.5]}
      width: {x: [0.05, 0.2], y: [0.05, 0.2], theta: [0.01, 0.05]}
      inputs: {v: [1, 4], omega: [0, 0.5]}
  # The closed loop under the baseline controller, with the obstacles.
  target:
    controller: baseline
    domain: domain
    initial: origin_box
    unsafe: obstacles
    template: quadratic
    horizon: 2
    simulation:
      samples: 32
      seed: 0
      bloat: {absolute: [0.02, 0.05, 0.1, 0.2]}

plans:
  # The paper's driving scenario (figure 4): T = 20 in steps of T_r = 2,
  # from the origin toward the target around the obstacles.
  paper:
    problem: plan_step
    base: drive
    safe:
      - controller: evade
        reference: {xu: x, yu: y}
    start: {x: 0, y: 0, theta: 0.8}
    sensing: {x: 0.05, y: 0.05, theta: 0.01}
    horizon: 20
    step: 2
    obstacles: obstacles
    target: target
    # Properties 1 and 2 of the paper, and the heading's period. They only
    # shape the MetaNN's query: every certificate is verified in the
    # original coordinates.
    symmetries:
      shift: [x, y]
      reflect: [y, theta, omega]
      period: {theta: 6.283185307179586}
    # The collision suite: seeded random layouts of box obstacles.
    scenarios:
      count: 100
      seed: 1
      obstacles: 3
      size: [0.5, 1.5]
      region: {x: [1, 9], y: [1, 9]}
      clearance: 1.5
  # The same scenario with obstacle-aware proposals: the base controller
  # tracks a route planned around the obstacles, a fan of constant inputs
  # is ranked by progress, clearance and smoothness, and a step is applied
  # only when a next step from its end is certified too.
  routed:
    problem: plan_step
    base: drive
    safe:
      - controller: evade
        reference: {xu: x, yu: y}
    start: {x: 0, y: 0, theta: 0.8}
    sensing: {x: 0.05, y: 0.05, theta: 0.01}
    horizon: 20
    step: 2
    obstacles: obstacles
    target: target
    symmetries:
      shift: [x, y]
      reflect: [y, theta, omega]
      period: {theta: 6.283185307179586}
    proposals:
      inputs: {v: [1, 2, 3, 4], omega: [-0.5, -0.25, 0, 0.25, 0.5]}
      route:
        states: [x, y]
        clearance: 0.6
        cell: 0.25
        ahead: 2.5
        reference: {xr: x, yr: y}
      cost: {progress: 1, clearance: 0.5, smoothness: 0.1}
      lookahead: true
      attempts: 4
    scenarios:
      count: 100
      seed: 1
      obstacles: 3
      size: [0.5, 1.5]
      region: {x: [1, 9], y: [1, 9]}
      clearance: 1.5
  passages:
    problem: plan_step
    base: drive
    safe:
      - controller: evade
        reference: {xu: x, yu: y}
    start: {x: 0, y: 0, theta: 0.8}
    sensing: {x: 0.05, y: 0.05, theta: 0.01}
    horizon: 20
    step: 2
    obstacles: obstacles
    target: target
    symmetries:
      shift: [x, y]
      reflect: [y, theta, omega]
      period: {theta: 6.283185307179586}
    proposals:
      inputs: {v: [1, 2, 3, 4], omega: [-0.5, -0.25, 0, 0.25, 0.5]}
      route:
        states: [x, y]
        clearance: 0.6
        cell: 0.25
        ahead: 2.5
        reference: {xr: x, yr: y}
      cost: {progress: 1, clearance: 0.5, smoothness: 0.1}
      lookahead: true
      attempts: 4
    # Narrow passages: two walls across the plane, each with one gap of
    # 1.5 to 2 turning radii (the family's least radius is 2: v = 1,
    # omega = 0.5).
    scenarios:
      count: 100
      seed: 2
      obstacles: 0
      walls: 2
      gap: [3, 4]
      thickness: 0.5
      region: {x: [2, 8], y: [2, 8]}
      clearance: 1.5
