# expect: 20:11 controller `hold` must give a feedback law for every input
system:
  name: t
  states: [x]
  inputs: [u]
  dynamics:
    x: u
controllers:
  hold: {constant: [u]}
sets:
  d: {box: {x: [-1, 1]}}
  i: {box: {x: [0, 0.1]}}
templates:
  q: {degree: 2}
problems:
  p: {controller: hold, domain: d, initial: i, template: q, horizon: 1}
plans:
  go:
    problem: p
    base: hold
    start: {x: 0}
    horizon: 4
    step: 1
