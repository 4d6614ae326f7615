# The Laub-Loomis model of enzymatic activity (ARCH-COMP NLN, 7 states):
# X0 is the box of half-width W around (1.2, 1.05, 1.5, 2.4, 1, 0.1, 0.45);
# ARCH-COMP's safety bound is x4 < 4.5 for W = 0.01 and 0.05, x4 < 5 for
# W = 0.1, over t in [0, 20]. Here: a working-region certificate over the
# horizon 20 against x4 >= 4.5 (resp. 5), within a domain box of ours.
system:
  name: laub_loomis
  states: [x1, x2, x3, x4, x5, x6, x7]
  dynamics:
    x1: 1.4*x3 - 0.9*x1
    x2: 2.5*x5 - 1.5*x2
    x3: 0.6*x7 - 0.8*x2*x3
    x4: 2 - 1.3*x3*x4
    x5: 0.7*x1 - x4*x5
    x6: 0.3*x1 - 3.1*x6
    x7: 1.8*x6 - 1.5*x2*x7
sets:
  domain:
    box: {x1: [-1, 6], x2: [-1, 6], x3: [-1, 6], x4: [-1, 6], x5: [-1, 6], x6: [-1, 6], x7: [-1, 6]}
  init_w0_01:
    box: {x1: [1.19, 1.21], x2: [1.04, 1.06], x3: [1.49, 1.51], x4: [2.39, 2.41], x5: [0.99, 1.01], x6: [0.09, 0.11], x7: [0.44, 0.46]}
  init_w0_05:
    box: {x1: [1.15, 1.25], x2: [1, 1.1], x3: [1.45, 1.55], x4: [2.35, 2.45], x5: [0.95, 1.05], x6: [0.05, 0.15], x7: [0.4, 0.5]}
  init_w0_1:
    box: {x1: [1.1, 1.3], x2: [0.95, 1.15], x3: [1.4, 1.6], x4: [2.3, 2.5], x5: [0.9, 1.1], x6: [0, 0.2], x7: [0.35, 0.55]}
  unsafe_4_5:
    box: {x1: [-1, 6], x2: [-1, 6], x3: [-1, 6], x4: [4.5, 6], x5: [-1, 6], x6: [-1, 6], x7: [-1, 6]}
  unsafe_5:
    box: {x1: [-1, 6], x2: [-1, 6], x3: [-1, 6], x4: [5, 6], x5: [-1, 6], x6: [-1, 6], x7: [-1, 6]}
templates:
  quadratic:
    degree: 2
problems:
  w0_01:
    description: W = 0.01, x4 < 4.5 on [0, 20].
    domain: domain
    initial: init_w0_01
    unsafe: unsafe_4_5
    template: quadratic
    mode: working-region
    horizon: 20
  w0_05:
    description: W = 0.05, x4 < 4.5 on [0, 20].
    domain: domain
    initial: init_w0_05
    unsafe: unsafe_4_5
    template: quadratic
    mode: working-region
    horizon: 20
  w0_1:
    description: W = 0.1, x4 < 5 on [0, 20].
    domain: domain
    initial: init_w0_1
    unsafe: unsafe_5
    template: quadratic
    mode: working-region
    horizon: 20
