"""Model updating (pipeline: results -> **updating**): identify rig parameters from measured FRFs and vibration.

parameters -> fast (frequency-domain evaluator, no time integration) -> objective -> driver (differential
evolution + local polish + identifiability) -> report. ``synth`` makes measurement sets with a known truth.
"""
