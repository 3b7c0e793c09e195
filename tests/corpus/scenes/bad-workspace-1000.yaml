bounds: [[0, 1000], [0, 1000]]
objects: [{type: circle, center: [500, 500], radius: 100}]
