esac:
  R: "abc"
