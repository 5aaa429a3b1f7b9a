"""Discrepancy diagnosis (docs/diagnosis.md).

Pipeline: measurements + rig -> ``data`` (records reduced to FRFs and 1X..3X harmonics) -> ``forward`` (FRFs at
rest and periodic steady states without time integration) -> ``candidates`` (every effect of the registry
:mod:`rotor_model.effects` at every location) -> ``engine`` (drift fit, screening, joint fits, admission test,
held-out selection) -> ``extended`` (the fitted effect's size, the extended rig) -> ``job`` (report.json,
report.md, figures, extended rig; ``onboard-rotor diagnose``). ``battery`` makes hidden-effect test sets.
"""
