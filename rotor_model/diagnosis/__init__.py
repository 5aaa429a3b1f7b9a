"""Discrepancy diagnosis (issue 6): hidden-effect battery and diagnosis engine."""
