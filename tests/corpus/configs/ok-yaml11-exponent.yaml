svm:
  sigma: 7e-2
position_noise: 1e-3
