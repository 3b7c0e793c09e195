target_cells: 1000000
