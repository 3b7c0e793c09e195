estimator: gp
gp:
  sigma: 1e-300
