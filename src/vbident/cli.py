"""The ``vbident`` command line: thin -- it parses, calls the library, prints.

Bad input (a scenario, a data file, an option) prints one clear message to stderr and exits
with code 2, never a traceback; so does work over a budget (:mod:`vbident.budget`). Every file
a command writes appears whole or not at all (:func:`_atomic`): Ctrl-C (exit 130) or SIGTERM
(exit 143) leaves no partial output behind, and the FE build process ends with the command.
"""

from __future__ import annotations

import contextlib
import functools
import math
import os
import signal
import sys
import time
from importlib import resources
from pathlib import Path
from typing import Optional

import typer

from vbident.errors import VbidentError

app = typer.Typer(add_completion=False, pretty_exceptions_enable=False, no_args_is_help=True,
                  help="Identify the parameters of vehicles crossing a bridge from its responses.")


# the optimisers of [identify] optimizer and --optimizer: vbident.identify.optimize.OPTIMIZERS,
# spelt out here because --help must not import the numerical library (tests/test_plots.py
# checks that the two agree)
OPTIMIZERS = ("ga", "de")


def _fail(message: str) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(2)


@functools.cache
def _offscreen() -> None:
    """Select matplotlib's off-screen backend (Agg), once, before the first figure: the command
    line writes files and never shows a window. The library's plot functions leave the backend
    alone; matplotlib is not imported until a command plots."""
    import matplotlib
    matplotlib.use("Agg")


def _scenario_file(path: Path) -> Path:
    """Argument callback: a scenario that is not a file is refused before the library (and its
    numerical imports) loads; the messages are the scenario reader's."""
    try:
        if path.is_dir():
            _fail(f"{path}: is a folder, not a scenario file")
        if not path.exists():
            _fail(f"{path}: the scenario file does not exist")
        if not path.is_file():
            _fail(f"{path}: is not a regular file (a scenario is a TOML text file)")
    except OSError as exc:                          # e.g. a file name too long for the system
        _fail(f"{str(path)[:120]}...: cannot be read ({exc.strerror or exc})")
    return path


@contextlib.contextmanager
def _atomic(path: Path):
    """Yield a temporary name in ``path``'s folder (same suffix, so that writers that go by it
    still work) and rename it onto ``path`` when the block ends normally; on any exception --
    Ctrl-C and SIGTERM included -- the temporary file is removed and ``path`` is left as it was."""
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.partial{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(OSError):
            if tmp.exists():
                tmp.unlink()


def _input_errors(fn):
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except VbidentError as exc:
            _fail(str(exc))
    return wrapper


@app.command()
@_input_errors
def simulate(
    scenario: Path = typer.Argument(..., callback=_scenario_file, help="scenario file (TOML)"),
    output: Path = typer.Option(..., "-o", "--output", help="CSV file to write: time plus one column per sensor"),
    noise: Optional[float] = typer.Option(None, "--noise", help="measurement noise level as a fraction of each channel's RMS (0.05 = 5 %); needs --seed"),
    seed: Optional[int] = typer.Option(None, "--seed", help="seed of the noise generator (>= 0)"),
    plot: Optional[Path] = typer.Option(None, "--plot", help="PNG file with one panel per sensor"),
    wheel_forces: bool = typer.Option(False, "--wheel-forces", help="add one column per wheel with its contact force (N, compressive positive): force_<vehicle>.<wheel>"),
) -> None:
    """Simulate the scenario's crossing and write the sensor responses to CSV."""
    from vbident.csvfiles import write_responses_csv
    from vbident.scenario import load_scenario
    from vbident.sensors import add_noise

    if noise is not None and not (math.isfinite(noise) and noise >= 0):
        _fail(f"--noise: {noise!r} is not allowed (a fraction >= 0, e.g. 0.05 for 5 %)")
    if seed is not None and seed < 0:
        _fail(f"--seed: {seed} is not allowed (an integer >= 0)")
    if noise is not None and seed is None:
        _fail("--noise needs --seed N so that the noise can be reproduced")
    _check_out("-o/--output", output, ".csv")
    _check_out("--plot", plot, ".png")
    t0 = time.perf_counter()
    built = load_scenario(scenario)
    crossing = built.crossing()
    _note_compile()
    result = crossing.simulate()
    values = result.responses[0]
    if noise:
        values = add_noise(values, noise, seed)
    extra = None
    if wheel_forces:
        extra = {f"force_{label}": result.contact_forces[0, j] for j, label in enumerate(result.contact_labels)}
    with _atomic(output) as tmp:
        write_responses_csv(tmp, result.time, result.sensor_names, values, extra)
    if plot is not None:
        from vbident.plots import plot_responses
        _offscreen()
        channels = [(s.name, s.kind, values[i]) for i, s in enumerate(built.sensors)]
        with _atomic(plot) as tmp:
            plot_responses(result.time, channels, title=str(scenario.name), path=tmp)
    elapsed = time.perf_counter() - t0
    typer.echo(f"wrote {output} ({len(result.time)} samples x {len(result.sensor_names)} sensors, "
               f"dt = {crossing.dt:g} s, {crossing.integrator}, {elapsed:.2f} s)")


@app.command()
@_input_errors
def modes(
    scenario: Path = typer.Argument(..., callback=_scenario_file, help="scenario file (TOML); only its \\[bridge] is used"),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="write the modes to this .npz modal file"),
    plot: Optional[Path] = typer.Option(None, "--plot", help="PNG file with the first mode shapes on the deck"),
) -> None:
    """Print the bridge's natural frequencies with a description of each mode."""
    from rich.console import Console
    from rich.table import Table

    from vbident.bridge import write_modal_npz
    from vbident.bridge.modal import describe_modes
    from vbident.scenario import load_bridge

    _check_out("-o/--output", output, ".npz")
    _check_out("--plot", plot, ".png")
    t0 = time.perf_counter()
    bridge = load_bridge(scenario)
    elapsed = time.perf_counter() - t0
    desc = describe_modes(bridge)
    table = Table(title=f"{scenario.name}: {bridge.n_modes} modes")
    table.add_column("mode", justify="right")
    table.add_column("Hz", justify="right")
    table.add_column("damping", justify="right")
    table.add_column("description")
    for k, (f, z, d) in enumerate(zip(bridge.frequencies_hz, bridge.damping_ratios, desc)):
        table.add_row(str(k + 1), f"{f:.3f}", f"{z:.3f}", d)
    Console().print(table)
    if output is not None:
        with _atomic(output) as tmp:
            write_modal_npz(tmp, bridge)
        typer.echo(f"wrote {output}")
    if plot is not None:
        from vbident.plots import plot_mode_shapes
        _offscreen()
        with _atomic(plot) as tmp:
            plot_mode_shapes(bridge, desc, path=tmp)
        typer.echo(f"wrote {plot}")
    typer.echo(f"bridge ready in {elapsed:.2f} s")


def _note_compile() -> None:
    """Have the simulator say on stderr when this run is about to compile a simulation kernel
    (the first run after an install; later runs load it from numba's cache): the notice comes
    from the dispatch itself (``integrate.COMPILE_NOTICE``), once per kernel, only for the
    versions the run really compiles."""
    from vbident import integrate

    said = set()

    def notice(name: str) -> None:
        if name not in said:
            said.add(name)
            typer.echo(f"compiling the {name} simulation kernel (once per installation: about 15 s on two "
                       "cores for an SDOF's, up to a minute for a truck's; later runs load it from the cache; "
                       "`vbident compile` compiles them all ahead)",
                       err=True)

    integrate.COMPILE_NOTICE = notice


def _check_out(opt: str, value: Optional[Path], suffix: Optional[str]) -> None:
    """Refuse an output file of option ``opt`` with another suffix than ``suffix`` (None: any)
    or in a folder that does not exist, before any work is done."""
    if value is None:
        return
    if suffix is not None and value.suffix.lower() != suffix:
        _fail(f"{opt}: {str(value)!r} should end in {suffix}")
    if not value.parent.is_dir():
        _fail(f"{opt}: the folder {str(value.parent)!r} does not exist")


def _print_result(result, console) -> None:
    from rich.table import Table

    from vbident.identify import POORLY_IDENTIFIED
    has_true = any(p.true is not None for p in result.parameters)
    table = Table(title=f"identified from {', '.join(result.sensors)}: J = {result.objective:.3e}, "
                        f"{result.evaluations} simulations, {result.elapsed_s:.1f} s")
    for col in ["vehicle", "parameter"] + (["true"] if has_true else []) + ["identified", "std", "std %"] + \
            (["error % (Eq. 28)"] if has_true else []):
        table.add_column(col, justify="left" if col in ("parameter",) else "right")
    for p in result.parameters:
        flag = " (poorly identified)" if p.poorly_identified else ""
        row = [str(p.vehicle), p.name + flag]
        if has_true:
            row.append("" if p.true is None else f"{p.true:.6g}")
        row += [f"{p.value:.6g}", f"{p.std:.3g}", f"{100 * p.relative_std:.3g}"]
        if has_true:
            row.append("" if p.error_pct is None else f"{p.error_pct:.3f}")
        table.add_row(*row)
    console.print(table)
    for g in result.gross_weight:
        line = f"gross vehicle weight {g['label']}: {g['value_N'] / 1e3:.2f} ± {g['std_N'] / 1e3:.2f} kN"
        if "true_N" in g:
            line += f" (true {g['true_N'] / 1e3:.2f} kN, error {g['error_pct']:.3f} %)"
        console.print(line)
    console.print(f"(std from the residual Jacobian at the optimum; 'poorly identified': std above "
                  f"{100 * POORLY_IDENTIFIED:.0f} % of the value)")
    post = result.posterior
    if post is not None:
        table = Table(title=f"posterior: {post.walkers} walkers x {post.steps} steps (burn {post.burn}), "
                            f"acceptance {post.acceptance_fraction:.2f}, {post.effective_samples:.0f} effective samples, "
                            f"{post.elapsed_s:.1f} s")
        for col in ("vehicle", "parameter", "mean", "median", "std", "2.5 %", "97.5 %", "tau (steps)"):
            table.add_column(col, justify="left" if col == "parameter" else "right")
        for i, p in enumerate(result.parameters):
            table.add_row(str(p.vehicle), p.name, f"{p.posterior_mean:.6g}", f"{p.posterior_median:.6g}",
                          f"{p.posterior_std:.3g}", f"{p.interval95[0]:.6g}", f"{p.interval95[1]:.6g}",
                          f"{post.autocorrelation_time[i]:.3g}")
        console.print(table)
        for g in result.gross_weight:
            lo, hi = g["interval95_N"]
            console.print(f"gross vehicle weight {g['label']}: 95 % interval {lo / 1e3:.2f} - {hi / 1e3:.2f} kN")
        for w in post.warnings:
            console.print(f"[bold yellow]posterior warning:[/] {w}")
    else:
        console.print("(interval95 in the result: value +- 1.96 std, linearised; --posterior samples it)")


def _run_identification(built, measured_values, settings, console, posterior=None):
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from vbident.identify import identify
    crossing = built.crossing()
    _note_compile()
    spec = built.identification
    total = settings.stages * settings.generations
    with Progress(TextColumn("[progress.description]{task.description}"), BarColumn(), TimeElapsedColumn(),
                  console=console, transient=True) as bar:
        task = bar.add_task("global search", total=total)

        def progress(best):
            bar.update(task, advance=1, description=f"global search, best J = {best:.3e}")
        result = identify(crossing, spec.parameter_list(), spec.sensors, measured_values, settings, progress)
    if posterior is not None:
        from vbident.identify import attach_posterior
        with console.status(f"sampling the posterior ({posterior.steps} steps)"):
            result = attach_posterior(result, posterior)
    return crossing, result


@app.command()
@_input_errors
def identify(
    scenario: Path = typer.Argument(..., callback=_scenario_file, help="scenario file (TOML) with an \\[identify] table"),
    measured: Path = typer.Option(..., "--measured", help="measured responses (CSV: time plus one column per sensor)"),
    output: Path = typer.Option(..., "-o", "--output", help="result file (JSON)"),
    plot: Optional[Path] = typer.Option(None, "--plot", help="PNG: measured vs reconstructed responses and convergence"),
    optimizer: Optional[str] = typer.Option(None, "--optimizer", help=f"override \\[identify] optimizer: {' or '.join(OPTIMIZERS)}"),
    seed: Optional[int] = typer.Option(None, "--seed", help="override \\[identify] seed"),
    posterior: Optional[bool] = typer.Option(None, "--posterior/--no-posterior",
                                             help="sample the posterior (emcee) after the fit; "
                                                  "overrides \\[identify] posterior"),
) -> None:
    """Identify the \\[identify] parameters from measured responses (paper Section 3)."""
    import json
    import warnings

    from rich.console import Console

    from vbident.measured import read_measured_csv
    from vbident.scenario import load_scenario

    _check_out("-o/--output", output, ".json")
    _check_out("--plot", plot, ".png")
    if seed is not None and seed < 0:
        _fail(f"--seed: {seed} is not allowed (an integer >= 0)")
    if optimizer is not None and optimizer not in OPTIMIZERS:
        _fail(f"--optimizer: {optimizer!r} is not allowed ({' or '.join(OPTIMIZERS)})")
    built = load_scenario(scenario)
    if built.identification is None:
        _fail(f"{scenario}: identify: missing (an [identify] table with sensors and parameters)")
    spec = built.identification
    settings = spec.settings(optimizer=optimizer, seed=seed)          # a ScenarioError names the file
    posterior_settings = spec.posterior_settings(enabled=posterior, seed=seed)
    crossing = built.crossing()
    crossing.check_budget(settings.population, record_states=False)   # a generation's batch, before any work
    kinds = [next(s.kind for s in built.sensors if s.name == n) for n in spec.sensors]
    console = Console(stderr=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        data = read_measured_csv(measured, spec.sensors, crossing.time, kinds=kinds)
    for w in caught:
        typer.echo(f"warning: {w.message}", err=True)
    crossing, result = _run_identification(built, data.values, settings, console, posterior_settings)
    with _atomic(output) as tmp:
        tmp.write_text(json.dumps(result.to_dict(), indent=2))
    _print_result(result, Console())
    typer.echo(f"wrote {output}")
    if plot is not None:
        import numpy as np

        from vbident.plots import plot_corner, plot_identification
        _offscreen()
        values = np.array([[p.value for p in result.parameters]])
        rec = crossing.simulate(values, names=[(p.vehicle, p.name) for p in result.parameters],
                                record_states=False)
        sel = [crossing.sensors.index(next(s for s in crossing.sensors if s.name == n)) for n in spec.sensors]
        channels = [(n, k, data.values[i], rec.responses[0, sel[i]]) for i, (n, k) in enumerate(zip(spec.sensors, kinds))]
        with _atomic(plot) as tmp:
            plot_identification(crossing.time, channels, result.history.best, title=str(scenario.name), path=tmp)
        typer.echo(f"wrote {plot}")
        if result.posterior is not None:
            corner_path = plot.with_name(plot.stem + "_corner.png")
            with _atomic(corner_path) as tmp:
                plot_corner(result.posterior, [p.true for p in result.parameters],
                            title=f"{scenario.name}: posterior", path=tmp)
            typer.echo(f"wrote {corner_path}")


@app.command()
@_input_errors
def calibrate(
    scenario: Path = typer.Argument(..., callback=_scenario_file, help="scenario file (TOML) with the known vehicle(s) and a \\[calibrate] table"),
    output: Path = typer.Option(..., "-o", "--output", help="calibrated modal model (.npz, for \\[bridge] kind = \"modal\"); "
                                                         "next to it: the report (.json), the road profile "
                                                         "(_road.csv, with road = true) and the influence lines "
                                                         "(_influence.csv)"),
) -> None:
    """Update the bridge's modal model (and estimate the road and the B-WIM influence lines) from
    crossings of a known vehicle (docs/calibration.md)."""
    import json
    import warnings

    from rich.console import Console
    from rich.table import Table

    from vbident.bridge.files import write_modal_npz
    from vbident.calibrate import as_modal, calibrate_scenario
    from vbident.scenario import load_scenario

    _check_out("-o/--output", output, ".npz")
    built = load_scenario(scenario)
    _note_compile()
    console = Console(stderr=True)
    with console.status("calibrating") as status, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cal = calibrate_scenario(built, str(scenario), status=lambda text: status.update(text))
    for w in caught:
        typer.echo(f"warning: {w.message}", err=True)
    result = cal.bridge
    with _atomic(output) as tmp:
        write_modal_npz(tmp, result.bridge if result is not None else as_modal(built.bridge))
    written = [output]
    report = dict(result.to_dict() if result is not None else {"update": []}, sensor_gains=cal.gains())
    if cal.road is not None:
        road_csv = output.with_name(output.stem + "_road.csv")
        with _atomic(road_csv) as tmp:
            cal.road.to_csv(tmp)
        report["road"] = dict(cal.road.to_dict(), file=road_csv.name, rounds=cal.rounds)
        written.append(road_csv)
    if cal.influence is not None:
        il_csv = output.with_name(output.stem + "_influence.csv")
        with _atomic(il_csv) as tmp:
            cal.influence.to_csv(tmp)
        report["influence_lines"] = {"file": il_csv.name, "sensors": list(cal.influence.sensors),
                                     "lanes": cal.influence.lanes.tolist(), "nodes": int(cal.influence.x.size),
                                     "smoothing": cal.influence.smoothing.tolist()}
        written.append(il_csv)
    json_path = output.with_suffix(".json")
    with _atomic(json_path) as tmp:
        tmp.write_text(json.dumps(report, indent=2))
    written.append(json_path)
    out = Console()
    if result is not None:
        table = Table(title=f"bridge calibrated from {len(result.objective_per_run)} run(s): J "
                            f"{sum(result.objective_initial_per_run):.3e} -> {result.objective:.3e}, "
                            f"{result.evaluations} simulations, {result.elapsed_s:.1f} s"
                            + (f"; continuation from {', '.join(f'{c:.3g}' for c in result.continuation)} Hz"
                               if result.continuation else ""))
        for col in ("item", "from", "to", "std", "determined"):
            table.add_column(col, justify="left" if col == "item" else "right")
        for it in result.items():
            table.add_row(it["label"], f"{it['from']:.4g}", f"{it['to']:.4g}", f"{it['std']:.2g}",
                          "yes" if it["determined"] else "no (the prior holds it)")
        out.print(table)
    if cal.road is not None:
        r = cal.road
        out.print(f"road: {r.x.size} nodes every {r.x[1] - r.x[0]:g} m over x = {r.x[0]:.2f} .. {r.x[-1]:.2f} m, "
                  f"RMS elevation {1e3 * float((r.elevation**2).mean()) ** 0.5:.2f} mm; J per run "
                  f"{', '.join(f'{a:.3g} -> {b:.3g}' for a, b in zip(r.objective_initial_per_run, r.objective_per_run))} "
                  f"({r.simulations} simulations, {r.elapsed_s:.1f} s)")
    if cal.gains():
        out.print("sensor gains (set [[sensors]] gain = ... in the scenarios that use the calibrated model): "
                  + ", ".join(f"{n} {g:.4f}" for n, g in cal.gains().items()))
    typer.echo("wrote " + ", ".join(str(p) for p in written))


@app.command()
@_input_errors
def sensitivity(
    scenario: Path = typer.Argument(..., callback=_scenario_file, help="scenario file (TOML)"),
    output: Path = typer.Option(..., "-o", "--output", help="PNG with the responses, nominal and with each parameter raised"),
    step: float = typer.Option(0.10, "--step", help="relative change of each parameter (0.10 = +10 %)"),
) -> None:
    """Responses with each parameter raised by 10 % (the paper's Figs. 5-7)."""
    from vbident.plots import plot_sensitivity
    from vbident.scenario import load_scenario
    from vbident.sensitivity import default_parameters
    from vbident.sensitivity import sensitivity as run_sensitivity

    _check_out("-o/--output", output, ".png")
    built = load_scenario(scenario)
    crossing = built.crossing()
    _note_compile()
    result = run_sensitivity(crossing, default_parameters(built), step=step)   # InputError: reported
    typer.echo(result.table())
    _offscreen()
    with _atomic(output) as tmp:
        plot_sensitivity(result, title=str(scenario.name), path=tmp)
    typer.echo(f"wrote {output}")


@app.command()
@_input_errors
def monitor(
    events_dir: Path = typer.Argument(..., help="folder of event files (*.json, docs/events.md)"),
    scenario: Path = typer.Option(..., "--scenario", help="bridge scenario (TOML): bridge, sensors, one \\[\\[vehicles]] template per axle "
                                               "configuration and \\[identify]"),
    db: Path = typer.Option(Path("results.sqlite"), "--db", help="SQLite results store (created; resumable)"),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="address of an existing Dask scheduler (default: a local cluster)"),
    workers: Optional[int] = typer.Option(None, "--workers", help="local worker processes (default: one per core)"),
) -> None:
    """Identify every crossing in EVENTS_DIR into the results store (resumable, each event once)."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from vbident.monitor.run import monitor as run_monitor
    if not events_dir.is_dir():
        _fail(f"EVENTS_DIR: {str(events_dir)!r} is not a folder")
    if workers is not None and workers < 1:
        _fail(f"--workers: {workers} is not allowed (>= 1)")
    _check_out("--db", db, None)
    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                  TimeElapsedColumn(), transient=True) as bar:
        task = bar.add_task("events", total=None)

        def progress(n, total, eid):
            bar.update(task, completed=n, total=total, description=f"events (last: {eid})")
        def compiling(names):
            typer.echo(f"compiling the {', '.join(names)} simulation kernel{'s' if len(names) > 1 else ''} first "
                       "(once per installation: up to a minute; `vbident compile` does it ahead)", err=True)
        counts = run_monitor(events_dir, scenario, db, scheduler=scheduler, workers=workers, progress=progress,
                             compiling=compiling)
    typer.echo(f"{db}: {counts['done']} done, {counts['failed']} failed, {counts['pending']} pending")


@app.command()
@_input_errors
def report(
    db: Path = typer.Option(..., "--db", help="results store written by vbident monitor"),
    output: Path = typer.Option(..., "-o", "--output", help="HTML file to write"),
    overweight: float = typer.Option(300.0, "--overweight-kn", help="gross weight (kN) above which a vehicle is listed"),
    pi0: float = typer.Option(0.95, "--pi0", help="COST 323: minimum share of results within the class tolerance "
                                                  "(take it from the specification for the test conditions)"),
) -> None:
    """A static HTML report of a results store: weights, errors vs B-WIM, accuracy classes."""
    from vbident.monitor.report import write_report
    if not db.is_file():
        _fail(f"--db: {str(db)!r} does not exist")
    if not 0.0 < pi0 < 1.0:
        _fail(f"--pi0: must be between 0 and 1 (exclusive), got {pi0!r}")
    _check_out("-o/--output", output, ".html")
    _offscreen()
    with _atomic(output) as tmp:
        write_report(db, tmp, overweight, pi0)
    typer.echo(f"wrote {output}")


@app.command()
@_input_errors
def reproduce(
    quick: bool = typer.Option(False, "--quick", help="a reduced set of cases (a few minutes)"),
    out: Path = typer.Option(Path("reproduction"), "--out", help="folder for results.json, report.md and the plots"),
    field: bool = typer.Option(True, "--field/--no-field", help="include the synthetic field study (Table 11)"),
) -> None:
    """Re-run the paper's case studies (Tables 2-10, Figs. 5-7) and a field study after Section 5."""
    from rich.console import Console

    from vbident.studies import reproduce as run
    if out.exists() and not out.is_dir():
        _fail(f"--out: {str(out)!r} exists and is not a folder")
    console = Console(stderr=True)
    _offscreen()
    result = run(out, quick=quick, field=field, progress=lambda msg: console.print(f"running {msg}"))
    typer.echo(f"wrote {out / 'results.json'}, {out / 'report.md'} and plots ({len(result['rows'])} rows, "
               f"{result['elapsed_s']:.0f} s)")


@app.command()
@_input_errors
def demo(
    noise: float = typer.Option(0.05, "--noise", help="measurement noise level (fraction of RMS)"),
    seed: int = typer.Option(1, "--seed", help="seed of the noise and of the optimiser"),
) -> None:
    """The main job end to end: simulate the paper's case, add noise, identify, report."""
    from rich.console import Console

    from vbident.scenario import load_scenario
    from vbident.sensors import add_noise

    if not (math.isfinite(noise) and 0 <= noise < 1):
        _fail(f"--noise: {noise!r} is not allowed (a fraction in [0, 1))")
    if seed < 0:
        _fail(f"--seed: {seed} is not allowed (an integer >= 0)")
    t0 = time.perf_counter()
    console = Console()
    with resources.as_file(resources.files("vbident") / "examples" / "paper_identify.toml") as path:
        built = load_scenario(path)
    spec = built.identification
    console.print(f"[bold]vbident demo[/bold]: the paper's SDOF vehicle (M = 5,000 kg, K = 1.0e6 N/m, "
                  f"C = 500 N s/m) at 10 m/s along route R2 of the 12 m slab bridge (50 modes, "
                  f"good road), measured at station S5 with {100 * noise:g} % noise (seed {seed}).")
    truth = built.crossing()
    _note_compile()
    clean = truth.simulate()
    sel = [truth.sensors.index(next(s for s in truth.sensors if s.name == n)) for n in spec.sensors]
    measured = add_noise(clean.responses[0, sel], noise, seed)
    crossing, result = _run_identification(built, measured, spec.settings(seed=seed), Console(stderr=True))
    _print_result(result, console)
    console.print(f"demo done in {time.perf_counter() - t0:.1f} s")


@app.command("compile")
@_input_errors
def compile_kernels(
    kernels: Optional[str] = typer.Option(None, "--kernels", help="comma-separated kernels: truck, general, sdof-lanes, "
                                          "sdof, newmark, rk4 (default: the exact integrator's four)"),
    every: bool = typer.Option(False, "--all", help="also the newmark and rk4 integrators' kernels"),
    jobs: int = typer.Option(0, "--jobs", help="kernels compiled at once, each in a process of its own (0: one per core)"),
    check: bool = typer.Option(False, "--check", help="compile nothing: list each kernel's state, exit 1 if one is not compiled"),
) -> None:
    """Compile the simulation kernels now (once per installation and CPU model), so that no later run waits for it."""
    from vbident import precompile

    chosen = precompile.names(kernels, every)
    if jobs < 0:
        _fail(f"--jobs: {jobs} is not allowed (>= 0; 0: one per core)")
    folder = precompile.cache_folder()
    if folder:
        typer.echo(f"numba's cache for this install: {folder}")
    width = max(len(k) for k in chosen)

    def line(name: str, state: str) -> None:
        info = precompile.KERNELS[name]
        typer.echo(f"  {name:<{width}}  {state:<20}  {info.integrator}: {info.used_by}")

    if check:
        states = precompile.status(chosen)
        for name, cached in states.items():
            line(name, "compiled" if cached else "not compiled")
        missing = [k for k, cached in states.items() if not cached]
        if missing:
            typer.echo(f"not compiled: {', '.join(missing)} (run: vbident compile --kernels {','.join(missing)})", err=True)
            raise typer.Exit(1)
        return

    def starting(todo: list[str], procs: int) -> None:
        typer.echo(f"compiling {len(todo)} of {len(chosen)} kernels, {procs} at a time (about 15 s for the sdof "
                   f"kernel, up to a minute for each other)", err=True)
    t0 = time.perf_counter()
    outcomes = precompile.compile_kernels(
        chosen, jobs, progress=lambda o: line(o.name, f"compiled in {o.seconds:.1f} s" if o.compiled else "cached"),
        starting=starting)
    made = sum(o.compiled for o in outcomes)
    typer.echo(f"{made} compiled, {len(outcomes) - made} cached already, in {time.perf_counter() - t0:.1f} s")


def _terminated(signum, frame) -> None:
    """SIGTERM (e.g. a time limit) ends the command as Ctrl-C does: by an exception, so that
    every ``finally`` runs -- partial outputs removed, the FE build process killed, the Dask
    cluster closed -- and the exit code is 143 (128 + SIGTERM)."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)     # a second SIGTERM ends at once
    typer.echo("terminated", err=True)
    raise SystemExit(128 + signal.SIGTERM)


def main() -> None:
    """Console entry point."""
    with contextlib.suppress(ValueError):             # not in the main thread: leave it alone
        signal.signal(signal.SIGTERM, _terminated)
    try:
        app()
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        sys.exit(130)


if __name__ == "__main__":
    main()
