# Lotka-Volterra predator-prey dynamics as in ARCH-COMP's LOVO benchmark
# (x' = 3x - 3xy, y' = xy - y), from its initial set x in [1.292, 1.308],
# y = 1, over about one period (t in [0, 3.64]). ARCH-COMP's benchmark is
# hybrid (a guard circle around the equilibrium (1, 1)); that part is not
# modelled here, and the unsafe set is ours: y >= 1.4 (the orbit through
# (1.3, 1) reaches y = 1.17; H = x - ln x + 3 (y - ln y) is conserved).
system:
  name: lotka_volterra
  states: [x, y]
  dynamics:
    x: 3*x - 3*x*y
    y: x*y - y
sets:
  domain:
    box: {x: [0.1, 3], y: [0.1, 3]}
  init:
    box: {x: [1.292, 1.308], y: [1, 1]}
  unsafe:
    box: {x: [0.1, 3], y: [1.4, 3]}
templates:
  quadratic:
    degree: 2
  quartic:
    degree: 4
problems:
  arch:
    description: One period from LOVO's initial set, against y >= 1.4.
    domain: domain
    initial: init
    unsafe: unsafe
    template: quartic
    mode: working-region
    horizon: 3.64
