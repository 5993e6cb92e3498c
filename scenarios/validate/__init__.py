"""Validation of the paper's visibility model (HPR) against what the rendered depth camera sees."""
