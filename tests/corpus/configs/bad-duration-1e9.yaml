duration: 1e9
