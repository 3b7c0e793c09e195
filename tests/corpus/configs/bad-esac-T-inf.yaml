esac:
  T: .inf
