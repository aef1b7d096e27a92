model: active_walker
lattice: {size: huge}
