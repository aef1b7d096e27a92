world: {map: maps/huge_extent.yaml}
flows:
  - {name: a, source: {rect: [100, 100, 200, 200]}, goals: [{rect: [3000, 3000, 3100, 3100]}], initial: 1}
