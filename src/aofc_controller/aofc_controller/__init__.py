"""Augmented adaptive output-feedback controller of Sections III-IV."""
