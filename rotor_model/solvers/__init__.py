"""Analyses (pipeline stage 7): free functions of a model returning frozen results."""
