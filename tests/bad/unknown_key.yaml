# expect: 5:3 unknown key `dynamcs`
system:
  name: t
  states: [x, y]
  dynamcs: {}
  dynamics:
    x: -x
    y: -2*y
sets:
  d: {box: {x: [-1, 1], y: [-1, 1]}}
  i: {box: {x: [0, 0.1], y: [0, 0.1]}}
templates:
  q: {degree: 2}
problems:
  p: {domain: d, initial: i, template: q}
