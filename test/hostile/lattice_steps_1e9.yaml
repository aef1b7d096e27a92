model: active_walker
lattice: {steps: 1000000000}
