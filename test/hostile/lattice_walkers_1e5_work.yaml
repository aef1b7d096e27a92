model: active_walker
lattice: {n_walkers: 100000, steps: 10000000, size: [1000, 1000]}
