"""``none``: the verdict that the baseline as given explains the records (no table in the rig file).

Diagnosis: the baseline model itself (0 fitted parameters); chosen when no extension, and no drift, predicts the
held-out records better beyond the noise. Battery: nothing changed (no drift either).
"""
from . import EffectType

EFFECT = EffectType(id="none", rank=0, summary="no discrepancy: the baseline as given", searched=False,
                    small_drift=False)
