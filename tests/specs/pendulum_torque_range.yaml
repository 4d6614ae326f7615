# A damped pendulum under a constant torque known only to lie in
# [-0.2, 0.2]: its rest point moves with the torque (theta = asin(tau)).
system:
  name: pend_torque
  states: [th, w]
  inputs: [tau]
  dynamics:
    th: w
    w: -sin(th) - 0.5*w + tau
controllers:
  hold: {constant: [tau]}
sets:
  domain: {box: {th: [-3, 3], w: [-3, 3]}}
  start: {box: {th: [0.3, 0.5], w: [-0.1, 0.1]}}
  danger: {box: {th: [1.2, 3], w: [-3, 3]}}
templates:
  quadratic: {degree: 2}
problems:
  reach:
    domain: domain
    initial: start
    unsafe: danger
    template: quadratic
    controller: hold
    inputs: {tau: [-0.2, 0.2]}
    horizon: 10
