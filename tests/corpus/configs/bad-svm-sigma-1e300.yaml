svm:
  sigma: 1e300
