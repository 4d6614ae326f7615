# A damped oscillator whose initial box lies far from its rest point: the
# trajectories spiral in, dipping to y = -1.66 on the way, just above the
# unsafe set. A closed-mode invariant must hold X0 and that whole dip;
# after a settling enclosure over [0, 6], one must hold only the small box
# of the states at t = 6 (`synth --settle`).
system:
  name: spiral
  states: [x, y]
  dynamics:
    x: y
    y: -x - 0.6*y + 0.1*x^2*y
sets:
  domain:
    box: {x: [-4, 4], y: [-4, 4]}
  init:
    box: {x: [2.0, 2.2], y: [-0.1, 0.1]}
  unsafe:
    box: {x: [-4, 4], y: [-4, -1.68]}
templates:
  quadratic:
    degree: 2
problems:
  safe:
    domain: domain
    initial: init
    unsafe: unsafe
    template: quadratic
    mode: working-region
    horizon: 6
