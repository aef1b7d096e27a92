world: {bounds: [0, 0, 400, 400]}
flows:
  - {name: a, source: {rect: [0, 0, 200, 200]}, goals: [{rect: [390, 390, 400, 400]}], initial: 150000}
  - {name: b, source: {rect: [200, 200, 400, 400]}, goals: [{rect: [0, 0, 10, 10]}], initial: 150000}
