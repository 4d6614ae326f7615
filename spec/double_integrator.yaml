# A second vehicle for the planner: a point mass accelerated in the plane.
# Its `routed` plan uses the same obstacle-aware proposals as the car's; its
# MetaNN is models/double_integrator_plan_step (made by
# scripts/plan_model.sh, see its header).
system:
  name: double_integrator
  description: A point mass in the plane, accelerated by two inputs.
  states: [x, y, vx, vy]
  inputs: [ax, ay]
  parameters:
    xr: 10
    yr: 10
    kp: 0.2
    kd: 0.8
    ku: 1
    xu: 0
    yu: 0
  dynamics:
    x: vx
    y: vy
    vx: ax
    vy: ay
controllers:
  hold:
    constant: [ax, ay]
  track:
    feedback:
      ax: kp*(xr - x) - kd*vx
      ay: kp*(yr - y) - kd*vy
  brake:
    feedback:
      ax: -kd*vx + ku*(x - xu)/(1 + (x - xu)^2 + (y - yu)^2)
      ay: -kd*vy + ku*(y - yu)/(1 + (x - xu)^2 + (y - yu)^2)
sets:
  domain:
    box: {x: [-20, 20], y: [-20, 20], vx: [-5, 5], vy: [-5, 5]}
  start:
    box: {x: [-0.1, 0.1], y: [-0.1, 0.1], vx: [-0.05, 0.05], vy: [-0.05, 0.05]}
  obstacle_a:
    box: {x: [3, 5], y: [4, 6]}
  obstacle_b:
    box: {x: [6, 8], y: [1, 3]}
  obstacles:
    union: [obstacle_a, obstacle_b]
  target:
    box: {x: [9.5, 10.5], y: [9.5, 10.5]}
templates:
  quadratic:
    states: [x, y, vx, vy]
    degree: 2
problems:
  plan_step:
    controller: hold
    domain: domain
    initial: start
    template: quadratic
    horizon: 1
    simulation:
      samples: 16
      seed: 0
      bloat: {absolute: [0.02, 0.05, 0.1, 0.2]}
    family:
      center: {x: [0, 0], y: [0, 0], vx: [-2, 2], vy: [-2, 2]}
      width: {x: [0.05, 0.2], y: [0.05, 0.2], vx: [0.02, 0.1], vy: [0.02, 0.1]}
      inputs: {ax: [-1, 1], ay: [-1, 1]}
plans:
  routed:
    problem: plan_step
    base: track
    safe:
      - controller: brake
        reference: {xu: x, yu: y}
    start: {x: 0, y: 0, vx: 0, vy: 0}
    sensing: {x: 0.05, y: 0.05, vx: 0.02, vy: 0.02}
    horizon: 30
    step: 1
    obstacles: obstacles
    target: target
    symmetries:
      shift: [x, y]
    proposals:
      inputs: {ax: [-1, -0.5, 0, 0.5, 1], ay: [-1, -0.5, 0, 0.5, 1]}
      route:
        states: [x, y]
        clearance: 0.6
        cell: 0.25
        ahead: 2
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
