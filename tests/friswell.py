"""Friswell, Penny, Garvey & Lees (2010), "Dynamics of Rotating Machines", Examples 5.9.x, built from raw parts.

Data as in physics.md 8.1 (also as encoded in petrobras/ross ``ross/tests/test_examples.py``): steel shaft
E = 211 GPa, G = 81.2 GPa, rho = 7810 kg/m^3, solid diameter 50 mm, length 1.5 m, Timoshenko with
kappa = 6(1+nu)/(7+6nu); steel disks 70 mm wide, bore 50 mm, OD 280 mm (disk 1) and 350 mm (disk 2).
"""
import numpy as np

from rotor_model.assembly import assemble
from rotor_model.elements import disk_inertia
from rotor_model.sections import isotropic_tube

E, G, RHO = 211e9, 81.2e9, 7810.0


def steel_section():
    nu = E / (2 * G) - 1
    kappa = 6 * (1 + nu) / (7 + 6 * nu)
    return isotropic_tube(0.0, 0.025, E, G, RHO, kappa=kappa)


def disk(od):
    m, Ip, Id = disk_inertia(0.070, od, 0.050, RHO)
    return m, Ip, Id


def example(n_el=6, disks=((0.5, 0.280), (1.0, 0.350)), bearings=((0.0,), (1.5,)), kxx=1e6, kzz=1e6, c=0.0,
            length=1.5):
    y = np.linspace(0.0, length, n_el + 1)
    node = lambda pos: int(np.argmin(np.abs(y - pos))) + 1
    ds = [(node(p), *disk(od)) for p, od in disks]
    brg = [(f"B{i + 1}", node(b[0]), [[kxx, 0], [0, kzz]], [[c, 0], [0, c]]) for i, b in enumerate(bearings)]
    return assemble(y, steel_section(), disks=ds, bearings=brg)
