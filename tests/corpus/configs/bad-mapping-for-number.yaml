noise: {a: 1}
svm:
  weight: [count]
