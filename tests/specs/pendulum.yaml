# A damped pendulum swinging from near the top: one validated enclosure of
# the whole ball X0 is too wide to miss the unsafe set (high angular
# speeds), pieces of it are not. Over [0, 6].
system:
  name: pendulum
  states: [th, w]
  dynamics:
    th: w
    w: -9.81*sin(th) - 0.4*w
sets:
  domain:
    box: {th: [-4, 4], w: [-8, 8]}
  init:
    ball: {center: {th: 2.4, w: 0}, radius: 0.15}
  unsafe:
    where: "w >= 6.2"
templates:
  quadratic:
    degree: 2
problems:
  swing:
    domain: domain
    initial: init
    unsafe: unsafe
    template: quadratic
    mode: working-region
    horizon: 6
