dt: 1e-12
