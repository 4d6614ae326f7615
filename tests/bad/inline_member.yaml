# expect: 9:48 set `u[2]` is empty
system:
  name: t
  states: [x, y]
  dynamics:
    x: -x
    y: -2*y
sets:
  u: {union: [{box: {x: [0.5, 1], y: [0, 1]}}, {}]}
  d: {box: {x: [-1, 1], y: [-1, 1]}}
  i: {box: {x: [0, 0.1], y: [0, 0.1]}}
templates:
  q: {degree: 2}
problems:
  p: {domain: d, initial: i, unsafe: u, template: q}
