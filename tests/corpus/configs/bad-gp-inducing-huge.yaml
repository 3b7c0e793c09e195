estimator: gp
gp:
  inducing: 5000
