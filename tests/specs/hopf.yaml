# A Hopf normal form: an unstable rest point at the origin inside an
# attracting unit circle. X0 is a small ball off the rest point, the unsafe
# set a half-plane beyond the circle (which reaches x + y = √2). Over the
# short horizon 0.5 the simulated region (bloated by 0.5) holds a validated
# enclosure: a horizon guarantee from the problem's own region, and the
# trajectories come back to a section of the circle, for all time.
system:
  name: hopf
  states: [x, y]
  dynamics:
    x: x - 2*y - x*(x^2 + y^2)
    y: 2*x + y - y*(x^2 + y^2)
sets:
  domain:
    box: {x: [-3, 3], y: [-3, 3]}
  init:
    ball: {center: {x: 0.3, y: 0.1}, radius: 0.1}
  unsafe:
    where: "x + y >= 1.6"
templates:
  quadratic:
    degree: 2
problems:
  cycle:
    domain: domain
    initial: init
    unsafe: unsafe
    template: quadratic
    mode: working-region
    horizon: 0.5
    simulation:
      bloat: {absolute: [0.5]}
