world: {bounds: [0, 0, 20, 10]}
flows:
  - {name: a, source: {rect: [1, 1, 3, 9]}, goals: [{rect: [17, 1, 19, 9]}], initial: 10, direction: [1, 0]}
