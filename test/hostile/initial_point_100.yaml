world: {bounds: [0, 0, 20, 10]}
flows:
  - {name: a, source: {point: [2, 5]}, goals: [{rect: [17, 1, 19, 9]}], initial: 100}
