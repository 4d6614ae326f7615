system:
  name: tutorial
  states: [x, y]
  dynamics:
    x: -x + x*y
    y: -y - x^2
sets:
  domain: {box: {x: [-2, 2], y: [-2, 2]}}
  start:  {box: {x: [0.5, 0.7], y: [0.3, 0.5]}}
  danger: {ball: {center: {x: 0.2, y: 0.6}, radius: 0.15}}
templates:
  quadratic: {degree: 2}
problems:
  reach:
    domain: domain
    initial: start
    unsafe: danger
    template: quadratic
    mode: closed
    horizon: 10
