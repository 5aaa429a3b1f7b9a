"""Checks of the crack law of the ROSS battery's crack sets (``generate.crack_class``), run by hand under ROSS.

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=$PWD /work/ross-venv/bin/python tools/ross_battery/check_crack.py

Prints (the committed output is ``check_crack.txt`` beside this file):

1. Rotation invariance. A crack turning with the rotor must give, at rotor angle ap, the frozen crack (the same
   ke, kn along the element's own axes) seen from a frame turned by ap: K(ap) = Q^T K_0 Q, with Q turning each
   node's (x, y) and (alpha, beta) by ap. Measured as max |K(ap) - Q^T K_0 Q| over 24 angles, over the size of the
   crack's variation max |K_open - K_closed| (the element with ke, kn = kcx, kcz against ko, ko).
   The corrected law must hold it to round-off; ROSS 3.1's own does not (the coupling it drops).
2. Where the coupling vanishes (ap = 0, 90, 180, 270 deg: cos ap sin ap = 0) the corrected law equals ROSS's own
   given the same crack stiffnesses (the compliance of the corrected one copied into ROSS's).
3. The crack stiffnesses of both: kcx / ko and kcz / ko (ROSS's cantilever tip stiffness with the crack's
   compliance, along and across the crack) at the battery's depths, with ROSS's Poisson ratio of the equivalent
   material and with ``CRACK_POISSON``.
"""
from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE.parents[1]))

import generate  # noqa: E402
import ross_rig  # noqa: E402

from rotor_model.rig import default_rig  # noqa: E402


def _turn(ap):
    c, s = np.cos(ap), np.sin(ap)
    T = np.array([[c, s], [-s, c]])
    Q = np.zeros((12, 12))
    for node in (0, 6):
        for pair in ((0, 1), (3, 4)):              # (x, y) and (alpha, beta) of each node
            idx = [node + pair[0], node + pair[1]]
            Q[np.ix_(idx, idx)] = T
    for k in (2, 5, 8, 11):                        # axial and torsional DOFs: untouched
        Q[k, k] = 1.0
    return Q


def _law(fault, ap):
    """ke, kn of the fault's breathing law at rotor angle ap (its gasch / mayes body, without the rotation)."""
    ko, kcx, kcz = fault.Ko[0, 0], fault.Kc[0, 0], fault.Kc[1, 1]
    if fault.crack_model == "Gasch":
        cs = sum((-1) ** i * np.cos((2 * i + 1) * ap) / (2 * i + 1) for i in range(18))
        return ((ko + kcx) / 2 + 4 / np.pi * (ko - kcx) / 2 * cs, (ko + kcz) / 2 + 4 / np.pi * (ko - kcz) / 2 * cs)
    return 0.5 * (ko + kcx) + 0.5 * (ko - kcx) * np.cos(ap), 0.5 * (ko + kcz) + 0.5 * (ko - kcz) * np.cos(ap)


def main():
    warnings.filterwarnings("ignore")
    rs = ross_rig._quiet_import()
    rig = default_rig()
    rotor = ross_rig.build_rotor(rig)
    n = 20
    print("1. rotation invariance, max |K(ap) - Q^T K_0 Q| / max |K_open - K_closed| over 24 angles (element 21)")
    for model in ("Mayes", "Gasch"):
        for variant in ("coupled", "as_shipped"):
            f = generate.crack_class(rs, variant)(rotor, n=n, depth_ratio=0.4, crack_model=model)
            ko, kcx, kcz = f.Ko[0, 0], f.Kc[0, 0], f.Kc[1, 1]
            scale = np.max(np.abs(f._compute_crack_stiffness_gasch_mayes(np.diag([kcx, kcz]))
                                  - f._compute_crack_stiffness_gasch_mayes(np.diag([ko, ko]))))
            worst = 0.0
            for ap in np.linspace(0.0, 2 * np.pi, 24, endpoint=False):
                ke, kn = _law(f, ap)
                K0 = f._compute_crack_stiffness_gasch_mayes(np.diag([ke, kn]))
                Q = _turn(ap)
                worst = max(worst, np.max(np.abs(f._crack_model(ap) - Q.T @ K0 @ Q)) / scale)
            print(f"   {model:5s} {variant:10s}: {worst:.2e}")
    print("2. corrected law against ROSS's own where the coupling vanishes, same crack stiffnesses: max rel. diff")
    for model in ("Mayes", "Gasch"):
        a = generate.crack_class(rs, "coupled")(rotor, n=n, depth_ratio=0.4, crack_model=model)
        b = generate.crack_class(rs, "as_shipped")(rotor, n=n, depth_ratio=0.4, crack_model=model)
        b.Kc = a.Kc
        worst = max(np.max(np.abs(a._crack_model(ap) - b._crack_model(ap))) / np.max(np.abs(b._crack_model(ap)))
                    for ap in (0.0, np.pi / 2, np.pi, 1.5 * np.pi))
        print(f"   {model:5s}: {worst:.2e}")
    nu = rotor.shaft_elements[n].material.Poisson
    print(f"3. crack stiffnesses, element 21 (ROSS's Poisson ratio of the equivalent material: {nu:.3f};"
          f" corrected: {generate.CRACK_POISSON})")
    print("   depth   kcx/ko  kcz/ko (ROSS nu)   kcx/ko  kcz/ko (corrected)")
    for d in (0.25, 0.3, 0.35, 0.4, 0.45, 0.5):
        a = generate.crack_class(rs, "as_shipped")(rotor, n=n, depth_ratio=d, crack_model="Mayes")
        b = generate.crack_class(rs, "coupled")(rotor, n=n, depth_ratio=d, crack_model="Mayes")
        print(f"   {d:.2f}   {a.Kc[0, 0] / a.Ko[0, 0]:.3f}   {a.Kc[1, 1] / a.Ko[0, 0]:.3f}"
              f"              {b.Kc[0, 0] / b.Ko[0, 0]:.3f}   {b.Kc[1, 1] / b.Ko[0, 0]:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
