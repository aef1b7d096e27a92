world: {bounds: [0, 0, 20, 10]}
flows:
  - {name: a, source: {rect: [0, 0, 20, 10]}, goals: [{rect: [18, 4, 20, 6]}], initial: 5e6}
