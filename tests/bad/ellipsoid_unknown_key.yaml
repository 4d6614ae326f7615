# expect: 10:46 unknown key `matrix` in an ellipsoid
system:
  name: t
  states: [x, y]
  dynamics:
    x: -x
    y: -2*y
sets:
  domain: {box: {x: [-2, 2], y: [-2, 2]}}
  init: {ellipsoid: {center: {x: 0.5, y: 1}, matrix: [[16, 0], [0, 4]], radii: {x: 1, y: 1}}}
templates:
  quadratic: {degree: 2}
problems:
  p:
    domain: domain
    initial: init
    template: quadratic
    mode: closed
    horizon: 1
