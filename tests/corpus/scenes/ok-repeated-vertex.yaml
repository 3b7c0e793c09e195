bounds: [[0, 1], [0, 1]]
objects: [{type: polygon, vertices: [[0.3, 0.3], [0.7, 0.3], [0.7, 0.3], [0.5, 0.7]]}]
