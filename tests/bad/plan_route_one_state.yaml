# expect: 27:33 `route.states` names two states (the plane of the route)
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
    proposals: {route: {states: [x]}}
