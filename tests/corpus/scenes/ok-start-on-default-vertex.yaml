bounds: [[0, 1], [0, 1]]
objects: [{type: polygon, vertices: [[0.1, 0.1], [0.3, 0.1], [0.2, 0.3]]}]
