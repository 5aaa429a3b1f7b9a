"""Discrepancy diagnosis (issue 6; docs/diagnosis.md).

Pipeline: measurements + rig -> ``data`` (records reduced to FRFs and 1X..3X harmonics) -> ``forward`` (FRFs at
rest and periodic steady states without time integration) -> ``candidates`` (every effect at every location) ->
``engine`` (drift fit, screening, joint fits, admission test, held-out selection) -> ``job`` (report.json,
report.md, figures, extended rig; ``onboard-rotor diagnose``). ``battery`` makes hidden-effect test sets.
"""
