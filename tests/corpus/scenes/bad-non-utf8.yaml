bounds: [[0, 1], [0, 1]]
name: été
objects: [{type: circle, center: [0.5, 0.5], radius: 0.1}]
