bounds: [[0, 100], [0, 100]]
objects: [{type: circle, center: [50, 50], radius: 10}]
