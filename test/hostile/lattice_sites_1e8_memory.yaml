model: active_walker
lattice: {size: [10000, 10000], steps: 1}
