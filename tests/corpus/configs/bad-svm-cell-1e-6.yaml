svm:
  cell: 1e-6
