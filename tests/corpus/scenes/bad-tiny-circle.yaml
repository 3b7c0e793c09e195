bounds: [[0, 1], [0, 1]]
objects: [{type: circle, center: [0.5, 0.5], radius: 1e-3}]
