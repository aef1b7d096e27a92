model: active_walker
lattice: {seed: 18446744073709551616}
