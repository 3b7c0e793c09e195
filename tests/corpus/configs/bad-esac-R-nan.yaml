esac:
  R: .nan
