svm:
  sigma: 1e-300
