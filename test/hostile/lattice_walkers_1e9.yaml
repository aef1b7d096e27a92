model: active_walker
lattice: {n_walkers: 1000000000}
