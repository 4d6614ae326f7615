# The Van der Pol oscillator (ARCH-COMP NLN, mu = 1), from X0 = [1.25, 1.55]
# x [2.35, 2.45]; ARCH-COMP's safety bound y <= 2.75 for t in [0, 7]. Here:
# a working-region certificate over the horizon 7 against y >= 2.75 (`reach`
# proves it for all time: the trajectories return to a section of the limit
# cycle, docs/methods.md).
system:
  name: van_der_pol
  states: [x, y]
  dynamics:
    x: y
    y: (1 - x^2)*y - x
sets:
  domain:
    box: {x: [-3, 3], y: [-4, 4]}
  init:
    box: {x: [1.25, 1.55], y: [2.35, 2.45]}
  unsafe:
    box: {x: [-3, 3], y: [2.75, 4]}
templates:
  quartic:
    degree: 4
problems:
  arch:
    domain: domain
    initial: init
    unsafe: unsafe
    template: quartic
    mode: working-region
    horizon: 7
