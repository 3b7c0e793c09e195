bounds: {x: [0, 1], y: [0, 1]}
objects: [{type: circle, center: [0.5, 0.5], radius: 0.1}]
