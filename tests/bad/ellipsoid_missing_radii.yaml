# expect: 10:21 missing key `radii` in an ellipsoid
system:
  name: t
  states: [x, y]
  dynamics:
    x: -x
    y: -2*y
sets:
  domain: {box: {x: [-2, 2], y: [-2, 2]}}
  init: {ellipsoid: {center: {x: 0.5, y: 1}, matrix: [[16, 0], [0, 4]]}}
templates:
  quadratic: {degree: 2}
problems:
  p:
    domain: domain
    initial: init
    template: quadratic
    mode: closed
    horizon: 1
