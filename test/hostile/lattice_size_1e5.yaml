model: active_walker
lattice: {size: [100000, 100000]}
