noise: "x"
