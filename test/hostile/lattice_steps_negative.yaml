model: active_walker
lattice: {steps: -1}
