position_noise: .inf
