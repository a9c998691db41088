"""Reference commands y_d(t)."""
