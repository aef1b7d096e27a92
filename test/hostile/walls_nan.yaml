world: {bounds: [0, 0, 20, 10], walls: [[[0, 0], [.nan, 0]]]}
flows:
  - {name: a, source: {rect: [1, 1, 3, 9]}, goals: [{rect: [17, 1, 19, 9]}], initial: 10}
