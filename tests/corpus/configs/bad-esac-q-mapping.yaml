esac:
  q: {}
