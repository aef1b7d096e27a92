world: {map: maps/ihdr_20000.yaml}
flows:
  - {name: a, source: {rect: [0.5, 0.5, 1, 1]}, goals: [{rect: [1.5, 1.5, 1.9, 1.9]}], initial: 1}
