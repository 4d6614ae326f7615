# Van der Pol with its damping held at a constant known only to lie in
# [0.97, 1.03] (ARCH-COMP's X0 and bound y >= 2.75): the limit cycle moves
# with mu, so the return to a section must hold for every value at once.
system:
  name: van_der_pol_mu_range
  states: [x, y]
  inputs: [mu]
  dynamics:
    x: y
    y: mu*(1 - x^2)*y - x
controllers:
  hold: {constant: [mu]}
sets:
  domain:
    box: {x: [-3, 3], y: [-4, 4]}
  init:
    box: {x: [1.25, 1.55], y: [2.35, 2.45]}
  unsafe:
    box: {x: [-3, 3], y: [2.75, 4]}
templates:
  quadratic:
    degree: 2
problems:
  arch:
    domain: domain
    initial: init
    unsafe: unsafe
    template: quadratic
    controller: hold
    inputs: {mu: [0.97, 1.03]}
    mode: working-region
    horizon: 7
