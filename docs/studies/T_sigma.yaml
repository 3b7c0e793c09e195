# IoU and area error against the eSAC horizon T and the SVM kernel width sigma on three shapes.
# 3 x 3 settings x 3 shapes x 2 seeds = 54 runs of 10 s (the paper's runs last 30 s; few seeds
# and short runs keep the study within 15 minutes on a shared 2-core machine).
# ergoprobe sweep docs/studies/T_sigma.yaml --out runs/sweep-T_sigma
scenes: [circle, triangle, clover]
seeds: 2
duration: 10
grid:
  esac.T: [0.4, 0.8, 1.6]
  svm.sigma: [0.04, 0.07, 0.12]
metrics: [iou, area_error]
