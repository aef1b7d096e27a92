world: {bounds: [0, 0, 20, 10]}
flows:
  - {name: a, source: {rect: [100, 100, 110, 110]}, goals: [{rect: [17, 1, 19, 9]}], initial: 10}
