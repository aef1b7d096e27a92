model: active_walker
lattice: {size: [1000000000, 1000000000]}
