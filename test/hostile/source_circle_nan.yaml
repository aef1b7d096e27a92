world: {bounds: [0, 0, 20, 10]}
flows:
  - {name: a, source: {circle: [2, 5, .nan]}, goals: [{rect: [17, 1, 19, 9]}], initial: 10}
