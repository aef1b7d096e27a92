world: {bounds: [0, 0, 20, 10]}
flows: []
