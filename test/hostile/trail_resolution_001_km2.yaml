world: {bounds: [0, 0, 1000, 1000]}
trail: {enabled: true, q: 1, resolution: 0.01}
flows:
  - {name: a, source: {rect: [1, 1, 3, 9]}, goals: [{rect: [17, 1, 19, 9]}], initial: 10}
