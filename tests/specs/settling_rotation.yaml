# A damped rotation with a fast third mode and a stable rest point at the
# origin: from X0 the trajectories swing once towards the unsafe set
# (y <= -1.9) and settle. Closed mode after a settling enclosure: near the
# rest point, a quadratic Lyapunov candidate of the linearisation
# (tests/guarantee.rs).
system:
  name: settling_rotation
  states: [x, y, z]
  dynamics:
    x: y
    y: -x - 0.5*y + 0.3*z
    z: -z + 0.2*x*y
sets:
  domain:
    box: {x: [-5, 5], y: [-5, 5], z: [-5, 5]}
  init:
    box: {x: [2.0, 2.2], y: [-0.1, 0.1], z: [0.9, 1.0]}
  unsafe:
    box: {x: [-5, 5], y: [-5, -1.9], z: [-5, 5]}
templates:
  q:
    degree: 2
problems:
  safe:
    domain: domain
    initial: init
    unsafe: unsafe
    template: q
    mode: working-region
    horizon: 8
