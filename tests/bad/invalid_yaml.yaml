# expect: 5:11 invalid YAML
system:
  name: t
  states: [x, y
  dynamics: {x: x}
