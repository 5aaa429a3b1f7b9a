"""Command-line tool ``onboard-rotor`` (pipeline: solvers -> results -> report -> **cli**).

Subcommands: ``modal``, ``campbell``, ``frf``, ``unbalance``, ``static``, ``simulate``, ``stability``,
``ply-table`` and ``main`` (the README's main job); ``synth`` (a measurement set with a known truth) and
``update`` (model updating from a measurement set, :mod:`rotor_model.updating.jobs`); ``diagnose`` (discrepancy
diagnosis of a measurement set, :mod:`rotor_model.diagnosis.job`). Each takes ``--rig FILE`` (default: the packaged default rig),
``--out DIR`` (default ``results/<subcommand>``; ``results`` for ``main``), ``--speed RPM`` where a speed applies
(default: the rig's ``operation.speed_rpm``), writes CSV tables and a PNG figure, and prints where it wrote
them. With ``--json`` the main results are printed as one JSON document on stdout (frequencies in Hz, damping
ratios, whirl directions, amplitudes in m, speeds in rpm, station names as in the rig file) and the "wrote ..."
lines go to stderr. Bad input (:class:`~rotor_model.errors.RigError`, :class:`~rotor_model.errors.AnalysisError`,
:class:`~rotor_model.measurements.MeasurementError`) and a missing optional dependency
(:class:`~rotor_model.errors.MissingExtraError`, naming the extra to install) end with a one-line message on stderr
and exit code 2. Progress lines (the ``rotor_model`` and ``scenarios`` loggers) go to stderr.

The main job's scenario step runs the study's cases through an FMU built beforehand in the repository
(``python build_fmu.py`` writes ``dist/OnboardRotor.fmu``; ``--fmu`` names another one), with the package
``scenarios`` (:func:`scenarios.run_all.run_all`).
"""
from __future__ import annotations

import argparse
import logging
import math
import sys
import time
from pathlib import Path

from .errors import AnalysisError, MissingExtraError, RigError, require

EXIT_BAD_INPUT = 2


def _common(p, *, speed=True, out_default=None):
    p.add_argument("--rig", metavar="FILE", default=None,
                   help="rig TOML file (default: the packaged default rig, rotor_model/data/default_rig.toml)")
    p.add_argument("--out", metavar="DIR", default=out_default,
                   help=f"output directory (default: {out_default or 'results/<subcommand>'})")
    p.add_argument("--json", action="store_true",
                   help="print the main results as one JSON document on stdout (messages go to stderr)")
    p.add_argument("--no-figures", action="store_true", help="write the CSV tables only")
    if speed:
        p.add_argument("--speed", metavar="RPM", type=float, default=None,
                       help="rotor speed [rpm] (default: the rig's operation.speed_rpm)")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="onboard-rotor",
        description="Composite-shaft rotor on a moving base: modal, Campbell, FRF, unbalance, static, time "
                    "response and stability analyses of a rig file.")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND", required=True)

    p = sub.add_parser("modal", help="complex modes: frequencies [Hz], damping ratios, whirl")
    _common(p)
    p.add_argument("--n-modes", type=int, default=8, help="number of modes reported (default 8)")
    p.add_argument("--undamped", action="store_true",
                   help="remove bearing dashpots and internal damping (undamped reference modes)")

    p = sub.add_parser("campbell", help="Campbell diagram and 1X critical speeds")
    _common(p, speed=False)
    p.add_argument("--max-speed", metavar="RPM", type=float, default=3000.0, help="top speed [rpm] (default 3000)")
    p.add_argument("--n-speeds", type=int, default=31, help="number of speeds 0..max (default 31)")
    p.add_argument("--n-modes", type=int, default=6, help="number of modes tracked (default 6)")

    p = sub.add_parser("frf", help="receptance FRFs from one station/direction to every sensor")
    _common(p)
    p.add_argument("--station", default="D2", help="excitation station name or N<k> (default D2)")
    p.add_argument("--direction", default="x", choices=("x", "z"), help="excitation direction (default x)")
    p.add_argument("--fmax", metavar="HZ", type=float, default=250.0, help="top frequency [Hz] (default 250)")
    p.add_argument("--n", type=int, default=1000, help="number of frequencies 0..fmax (default 1000)")

    p = sub.add_parser("unbalance", help="steady 1X unbalance response and orbits")
    _common(p)

    p = sub.add_parser("static", help="static deflection under gravity")
    _common(p)

    p = sub.add_parser("simulate", help="time response, fixed base or sinusoidal base motion")
    _common(p)
    p.add_argument("--t-end", metavar="S", type=float, default=1.0, help="end time [s] (default 1)")
    p.add_argument("--dt", metavar="S", type=float, default=1e-3, help="time step [s] (default 0.001)")
    for axis, unit in (("x", "M"), ("y", "M"), ("z", "M"), ("rx", "RAD"), ("ry", "RAD"), ("rz", "RAD")):
        p.add_argument(f"--base-{axis}-amp", metavar=unit, type=float, default=0.0,
                       help=f"amplitude of base_{axis} = A sin(2 pi f t) [{unit.lower()}]")
    p.add_argument("--base-freq", metavar="HZ", type=float, default=1.0,
                   help="frequency f of the sinusoidal base motion [Hz] (default 1)")
    p.add_argument("--reduction", metavar="HZ", type=float, default=None,
                   help="modal reduction: keep modes below HZ plus static corrections (default: full model)")

    p = sub.add_parser("stability", help="internal-damping stability threshold speed")
    _common(p, speed=False)
    p.add_argument("--max-speed", metavar="RPM", type=float, default=30000.0,
                   help="search limit [rpm] (default 30000)")
    p.add_argument("--n-grid", type=int, default=40, help="bracketing grid size (default 40)")

    p = sub.add_parser("ply-table", help="SHBT ply table and homogenised section")
    _common(p, speed=False)

    p = sub.add_parser("main", help="the main job: every analysis, summary.json and report.md")
    _common(p, speed=False, out_default="results")
    p.add_argument("--max-speed", metavar="RPM", type=float, default=3000.0,
                   help="Campbell top speed [rpm] (default 3000)")
    p.add_argument("--n-speeds", type=int, default=31, help="Campbell speeds (default 31)")
    p.add_argument("--n", type=int, default=1000, help="FRF frequencies (default 1000)")
    p.add_argument("--no-scenarios", action="store_true",
                   help="skip the scenario step (the study's Figs. 7-12 through the FMU into <out>/scenarios)")
    p.add_argument("--fmu", metavar="PATH", default="dist/OnboardRotor.fmu",
                   help="the FMU the scenarios run through, built by the repository's `python build_fmu.py` "
                        "(default dist/OnboardRotor.fmu)")
    p.add_argument("--scenario-stop-time", metavar="S", type=float, default=None,
                   help="end time of the scenario runs [s] (default 10, as the study)")

    p = sub.add_parser("synth", help="write a synthetic measurement set with a known truth")
    p.add_argument("out_dir", metavar="OUT_DIR", help="folder of the measurement set (created)")
    p.add_argument("--rig", metavar="FILE", default=None, help="baseline rig TOML file (default: the packaged rig)")
    p.add_argument("--set", metavar="NAME=VALUE", action="append", default=[], dest="assign",
                   help="truth value of a rig parameter, e.g. bearing1.kzz=2.4e5 (repeatable; SI or the unit the "
                        "name says)")
    p.add_argument("--records", default="frf_d2x,frf_d2z,run_992",
                   help="comma list of record ids: frf_<station><x|z> (impact FRF at rest), run_<rpm> (unbalance "
                        "run) (default frf_d2x,frf_d2z,run_992)")
    p.add_argument("--noise", type=float, default=0.01,
                   help="noise std as a fraction of each record's RMS (default 0.01)")
    p.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    p.add_argument("--fmax", metavar="HZ", type=float, default=250.0, help="FRF top frequency [Hz] (default 250)")
    p.add_argument("--n-freq", type=int, default=500, help="FRF frequency lines (default 500)")
    p.add_argument("--json", action="store_true", help="print the set's summary as JSON on stdout")

    p = sub.add_parser("update", help="model updating: identify rig parameters from a measurement set")
    p.add_argument("set_dir", metavar="SET_DIR", help="measurement set folder (rotor-measurements/1)")
    p.add_argument("--out", metavar="DIR", required=True, help="output directory")
    p.add_argument("--params", default=None,
                   help="comma list of parameter names, or 'table3' (default: the 22 Table 3 parameters)")
    p.add_argument("--bounds", metavar="NAME=LO:HI", action="append", default=[],
                   help="search bounds of a parameter (repeatable; default: Table 3's limits)")
    p.add_argument("--seed", type=int, default=0, help="differential-evolution seed (default 0)")
    p.add_argument("--workers", type=int, default=1, help="parallel processes for the population (default 1)")
    p.add_argument("--dask", metavar="ADDRESS", default=None,
                   help="evaluate the population on an existing Dask cluster (needs 'distributed')")
    p.add_argument("--maxiter", type=int, default=None, help="DE generations (default: the driver's, 60)")
    p.add_argument("--popsize", type=int, default=None,
                   help="DE population per parameter (default: the driver's, 10)")
    p.add_argument("--no-polish", action="store_true", help="skip the final least-squares polish")
    p.add_argument("--moving-base", action="store_true",
                   help="also use records with base motion (time integration; slow)")
    p.add_argument("--no-figures", action="store_true", help="write the rig and the reports only")
    p.add_argument("--json", action="store_true", help="print the update report as JSON on stdout")

    p = sub.add_parser("diagnose", help="discrepancy diagnosis: name the effect the baseline misses, fit it, "
                                        "measure the held-out gain")
    p.add_argument("set_dir", metavar="SET_DIR", help="measurement set folder (rotor-measurements/1)")
    p.add_argument("--out", metavar="DIR", required=True, help="output directory")
    p.add_argument("--workers", type=int, default=1, help="parallel processes for the screening (default 1)")
    p.add_argument("--held-out", default=None,
                   help="comma list of record ids to hold out (default: the median-speed run and the last FRF)")
    p.add_argument("--effects", default=None,
                   help="comma list of effect ids to look for (default: all)")
    p.add_argument("--model-tolerance", type=float, default=None,
                   help="relative discrepancy below which model and data count as equal (default 3e-4; raise it "
                        "for data simulated with coarse time steps, e.g. 2e-3 for 1 ms at ~1000 rpm)")
    p.add_argument("--line-folds", action="store_true",
                   help="hold out the odd lines of the last FRF instead of the whole FRF (each FRF enters as two "
                        "records of alternate lines; see docs/diagnosis.md, Limits)")
    p.add_argument("--no-figures", action="store_true", help="write the reports and the extended rig only")
    p.add_argument("--json", action="store_true", help="print the diagnosis report as JSON on stdout")
    return ap


def _run_diagnose(args):
    from .diagnosis.engine import EFFECTS
    from .diagnosis.job import run_diagnose
    held = None if args.held_out is None else [s.strip() for s in args.held_out.split(",") if s.strip()]
    effects = EFFECTS if args.effects is None else tuple(s.strip() for s in args.effects.split(",") if s.strip())
    bad = [e for e in effects if e not in EFFECTS]
    if bad or not effects:
        raise AnalysisError(f"--effects: expected a comma list of effect ids among {list(EFFECTS)}, got "
                            f"{args.effects!r}")
    if not (isinstance(args.workers, int) and 1 <= args.workers <= 64):
        raise AnalysisError(f"--workers: expected an integer in [1, 64], got {args.workers!r}")
    tol = args.model_tolerance
    if tol is not None and not (0.0 <= tol <= 0.1):
        raise AnalysisError(f"--model-tolerance: expected a relative value in [0, 0.1], got {tol!r}")
    return run_diagnose(args.set_dir, args.out, workers=args.workers, held_out=held, effects=effects,
                        figures_=not args.no_figures, model_tolerance=tol, line_folds=args.line_folds)


def _run_updating(args, argv):
    from .updating import jobs
    if args.command == "synth":
        from .rig import load_rig
        rig = load_rig(args.rig)
        values = jobs.parse_assignments(args.assign, rig)
        records = [r.strip() for r in args.records.split(",") if r.strip()]
        if not records:
            raise AnalysisError(f"--records: expected a comma list of record ids, got {args.records!r}")
        return jobs.run_synth(rig, args.out_dir, values=values, records=records, noise=args.noise, seed=args.seed,
                              fmax_hz=args.fmax, n_freq=args.n_freq, rig_path=args.rig)
    cmd = "onboard-rotor " + " ".join(argv if argv is not None else sys.argv[1:])
    return jobs.run_update(args.set_dir, args.out, params=args.params, bounds=args.bounds, seed=args.seed,
                           workers=args.workers, dask=args.dask, maxiter=args.maxiter, popsize=args.popsize,
                           polish=not args.no_polish, moving_base=args.moving_base, figures=not args.no_figures,
                           command=cmd)


def _summary_lines(cmd, doc):
    """What synth/update print after the 'wrote' lines."""
    if cmd == "synth":
        yield f"measurement set written to {doc['set']} (records {', '.join(doc['records'])})"
        for k, v in doc["truth"].items():
            yield f"truth {k} = {v:.6g} (baseline {doc['baseline'][k]:.6g})"
        if not doc["truth"]:
            yield "truth = the baseline rig (no --set given)"
    elif cmd == "update":
        ob = doc["objective"]
        yield f"J = {ob['initial']:.6g} -> {ob['final']:.6g} (1 = noise level)"
        for n, p in doc["parameters"].items():
            flag = "" if p["identifiable"] else "  (poorly identifiable)"
            yield f"{n} = {p['updated']:.6g} (initial {p['initial']:.6g}, rel. std {p['relative_std']:.3g}){flag}"
    elif cmd == "diagnose":
        g = doc["gain"]
        yield f"cause: {doc['cause']} ({doc['extended_model']['label']})"
        yield (f"gain: J {g['baseline']:.4g} -> {g['extended']:.4g} on "
               f"{', '.join(g['held_out_records']) or 'the training records'} (1 = noise level)")
        for f in doc["findings"][:4]:
            yield f"  {f['effect']}: weight {f['score']:.3g}"


def _scenario_fmu(args) -> Path:
    """The FMU of the main job's scenario step, checked before any analysis runs."""
    require("fmpy", "fmu")
    stop = args.scenario_stop_time
    if stop is not None:
        n = round(stop / 1e-3) if math.isfinite(stop) else 0
        if not (n >= 1 and abs(n * 1e-3 - stop) <= 1e-9 * stop):
            raise AnalysisError(f"--scenario-stop-time: expected a positive multiple of the 1 ms step [s], got "
                                f"{stop!r}")
    fmu = Path(args.fmu)
    if not fmu.is_file():
        raise AnalysisError(f"--fmu: expected a built FMU (run `python build_fmu.py` in the repository, or skip the "
                            f"scenarios with --no-scenarios), got {str(fmu)!r}: no such file")
    return fmu


class _Stderr(logging.Handler):
    """Progress lines on the current ``sys.stderr`` (looked up at each message, so a redirected stream works)."""

    def emit(self, record):
        print(self.format(record), file=sys.stderr, flush=True)


def _run(args):
    from . import report
    from .assembly import build_model
    from .rig import load_rig

    rig = load_rig(args.rig)
    out = Path(args.out) if args.out else Path("results") / args.command
    figs = not args.no_figures
    speed = getattr(args, "speed", None)
    if speed is None:
        speed = rig.speed_rpm
    cmd = args.command
    if cmd == "ply-table":
        return report.run_ply_table(rig, out, figures=figs)
    if cmd == "main":
        fmu = None if args.no_scenarios else _scenario_fmu(args)   # checked before the analyses run
        res = report.run_main(rig, out, campbell_max_rpm=args.max_speed, campbell_n=args.n_speeds, frf_n=args.n,
                              figures=figs)
        if fmu is not None:  # scenario step: every study case through the FMU (the scenarios package)
            from scenarios.run_all import run_all
            res = report.add_scenarios(res, out, run_all(out / "scenarios", fmu, args.scenario_stop_time,
                                                         figures=figs))
        return res
    model = build_model(rig)
    if cmd == "modal":
        return report.run_modal(rig, model, out, speed_rpm=speed, n_modes=args.n_modes, undamped=args.undamped,
                                figures=figs)
    if cmd == "campbell":
        return report.run_campbell(rig, model, out, max_speed_rpm=args.max_speed, n_speeds=args.n_speeds,
                                   n_modes=args.n_modes, figures=figs)
    if cmd == "frf":
        return report.run_frf(rig, model, out, station=args.station, direction=args.direction, speed_rpm=speed,
                              fmax_hz=args.fmax, n=args.n, stem="frf", figures=figs)
    if cmd == "unbalance":
        return report.run_unbalance(rig, model, out, speed_rpm=speed, figures=figs)
    if cmd == "static":
        return report.run_static(rig, model, out, speed_rpm=speed, figures=figs)
    if cmd == "simulate":
        amps = {a: getattr(args, f"base_{a}_amp") for a in ("x", "y", "z", "rx", "ry", "rz")}
        return report.run_simulate(rig, model, out, speed_rpm=speed, t_end=args.t_end, dt=args.dt,
                                   base_amplitudes=amps, base_frequency_hz=args.base_freq,
                                   reduction_hz=args.reduction, figures=figs)
    if cmd == "stability":
        return report.run_stability(rig, model, out, max_speed_rpm=args.max_speed, n_grid=args.n_grid,
                                    figures=figs)
    raise AssertionError(cmd)  # argparse restricts the choices


def main(argv=None) -> int:
    """Entry point of ``onboard-rotor``; returns the exit code (0 ok, 2 bad input)."""
    args = build_parser().parse_args(argv)
    msg_stream = sys.stderr if args.json else sys.stdout

    t0 = time.perf_counter()
    from .measurements import MeasurementError
    handler = _Stderr()
    loggers = [logging.getLogger(n) for n in ("rotor_model", "scenarios")]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.addHandler(handler)
        lg.setLevel(logging.INFO)
    try:
        if args.command in ("synth", "update"):
            res = _run_updating(args, argv)
        elif args.command == "diagnose":
            res = _run_diagnose(args)
        else:
            res = _run(args)
    except (RigError, AnalysisError, MeasurementError, MissingExtraError) as exc:
        print(f"onboard-rotor {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    finally:
        for lg, level in zip(loggers, levels):
            lg.removeHandler(handler)
            lg.setLevel(level)
    for f in res.files:
        print(f"wrote {f}", file=msg_stream)
    if args.command == "main":
        print(f"main job done in {time.perf_counter() - t0:.1f} s", file=msg_stream)
    for line in _summary_lines(args.command, res.doc):
        print(line, file=msg_stream)
    if args.json:
        from .io_results import dumps
        sys.stdout.write(dumps(res.doc) + "\n")
        sys.stdout.flush()
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
