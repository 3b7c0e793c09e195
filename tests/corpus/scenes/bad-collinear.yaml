bounds: [[0, 1], [0, 1]]
objects: [{type: polygon, vertices: [[0.2, 0.2], [0.5, 0.2], [0.8, 0.2]]}]
