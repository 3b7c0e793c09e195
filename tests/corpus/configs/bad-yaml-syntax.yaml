esac:
  T: [0.8
K: 3
