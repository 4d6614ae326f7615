# expect: 14:76 closed mode needs X0 inside the working region
system:
  name: t
  states: [x, y]
  dynamics:
    x: -x
    y: -2*y
sets:
  d: {box: {x: [-1, 1], y: [-1, 1]}}
  i: {box: {x: [0, 0.1], y: [0, 0.1]}}
templates:
  q: {degree: 2}
problems:
  p: {domain: d, initial: i, template: q, mode: closed, initial_in_region: optional}
