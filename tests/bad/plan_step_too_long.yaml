# expect: 24:11 `step` (2) must not exceed `horizon` (1)
system:
  name: t
  states: [x]
  inputs: [u]
  dynamics:
    x: u
controllers:
  hold: {constant: [u]}
  go: {feedback: {u: -x}}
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
    base: go
    start: {x: 0}
    horizon: 1
    step: 2
