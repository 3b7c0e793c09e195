# The paper's loop where our defaults differ from it (docs/experiments.md, "Why claims fail"):
#   ergoprobe reproduce fig1b shapes sine multi --config examples/paper-settings.yaml --out DIR
# The estimate is the paper's {P >= 0.5}; the target density is the paper's: the posterior
# itself, not kept in a band inside the estimate, no uniform share, no novelty term.
# The actuator limit stays ours (esac.u_max = 6): the paper gives none.
estimate_level: 0.5
target:
  band: null
  uniform: 0.0
  uniform_3d: null  # in 3D too
  novelty: null
