"""The study's base-excitation cases (Figs. 7-12) run through the FMU with fmpy (pipeline: rotor_model -> FMU ->
**scenarios**).

An importable package shipped with onboard-rotor (it needs the ``[fmu]`` extra: fmpy; figures need ``[plots]``)
and a set of scripts (``python scenarios/run_all.py``, ``python scenarios/fig09_translations.py`` ...). The main
job calls :func:`scenarios.run_all.run_all` with an FMU built beforehand by the repository's ``build_fmu.py``::

    from scenarios.run_all import run_all
    summary = run_all("results/scenarios", "dist/OnboardRotor.fmu")

Progress goes to the ``scenarios`` logger (the scripts and ``onboard-rotor main`` print it on stderr).
"""
