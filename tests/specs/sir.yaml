# SIR epidemic: every state with i = 0 is at rest, so trajectories come to
# rest at different points of a plane of rest points, and no bounded
# invariant with a strictly entering boundary holds them.
system:
  name: sir
  states: [s, i, r]
  parameters: {beta: 0.3, gamma: 0.1}
  dynamics:
    s: -beta*s*i
    i: beta*s*i - gamma*i
    r: gamma*i
sets:
  domain: {box: {s: [0, 1], i: [0, 1], r: [0, 1]}}
  start: {box: {s: [0.95, 0.99], i: [0.01, 0.05], r: [0, 0]}}
  danger: {box: {i: [0.4, 1]}}
templates:
  quadratic: {degree: 2}
problems:
  epidemic: {domain: domain, initial: start, unsafe: danger, template: quadratic, horizon: 100}
