model: active_walker
lattice: {D: .nan}
