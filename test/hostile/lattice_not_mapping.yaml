model: active_walker
lattice: [1, 2]
