model: active_walker
lattice: {gravity: 9.81}
