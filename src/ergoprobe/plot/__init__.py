"""Figures. The only modules of ergoprobe that import matplotlib; they read saved results."""
