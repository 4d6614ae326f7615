# expect: 15:46 closed mode needs a convex working region
system:
  name: t
  states: [x, y]
  dynamics:
    x: -x
    y: -2*y
sets:
  d: {box: {x: [-1, 1], y: [-1, 1]}}
  i: {box: {x: [0, 0.1], y: [0, 0.1]}}
  u: {union: [d, i]}
templates:
  q: {degree: 2}
problems:
  p: {domain: d, initial: i, working_region: u, template: q, mode: closed}
