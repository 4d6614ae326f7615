# expect: 27:26 `w` is not an input
system:
  name: t
  states: [x]
  inputs: [u]
  parameters: {xr: 1}
  dynamics:
    x: u
controllers:
  hold: {constant: [u]}
  go: {feedback: {u: xr - x}}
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
    safe: {controller: go, reference: {xr: x}}
    start: {x: 0}
    horizon: 4
    step: 1
    proposals: {inputs: {w: [1, 2]}}
