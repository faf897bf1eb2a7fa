"""The ``vbident`` command line: thin -- it parses, calls the library, prints.

Bad input (a scenario, a data file, an option) prints one clear message to stderr and exits
with code 2, never a traceback.
"""

from __future__ import annotations

import functools
import sys
import time
from importlib import resources
from pathlib import Path
from typing import Optional

import numpy as np
import typer

from vbident.errors import VbidentError

app = typer.Typer(add_completion=False, pretty_exceptions_enable=False, no_args_is_help=True,
                  help="Identify the parameters of vehicles crossing a bridge from its responses.")


def _fail(message: str) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(2)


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
    scenario: Path = typer.Argument(..., help="scenario file (TOML)"),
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

    if noise is not None and not (np.isfinite(noise) and noise >= 0):
        _fail(f"--noise: {noise!r} is not allowed (a fraction >= 0, e.g. 0.05 for 5 %)")
    if seed is not None and seed < 0:
        _fail(f"--seed: {seed} is not allowed (an integer >= 0)")
    if noise is not None and seed is None:
        _fail("--noise needs --seed N so that the noise can be reproduced")
    if output.suffix.lower() != ".csv":
        _fail(f"-o/--output: {str(output)!r} should end in .csv")
    if not output.parent.is_dir():
        _fail(f"-o/--output: the folder {str(output.parent)!r} does not exist")
    if plot is not None and plot.suffix.lower() != ".png":
        _fail(f"--plot: {str(plot)!r} should end in .png")
    if plot is not None and not plot.parent.is_dir():
        _fail(f"--plot: the folder {str(plot.parent)!r} does not exist")
    t0 = time.perf_counter()
    built = load_scenario(scenario)
    crossing = built.crossing()
    result = crossing.simulate()
    values = result.responses[0]
    if noise:
        values = add_noise(values, noise, seed)
    extra = None
    if wheel_forces:
        extra = {f"force_{label}": result.contact_forces[0, j] for j, label in enumerate(result.contact_labels)}
    write_responses_csv(output, result.time, result.sensor_names, values, extra)
    if plot is not None:
        from vbident.plots import plot_responses
        channels = [(s.name, s.kind, values[i]) for i, s in enumerate(built.sensors)]
        plot_responses(plot, result.time, channels, title=str(scenario.name))
    elapsed = time.perf_counter() - t0
    typer.echo(f"wrote {output} ({len(result.time)} samples x {len(result.sensor_names)} sensors, "
               f"dt = {crossing.dt:g} s, {crossing.integrator}, {elapsed:.2f} s)")


@app.command()
@_input_errors
def modes(
    scenario: Path = typer.Argument(..., help="scenario file (TOML); only its [bridge] is used"),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="write the modes to this .npz modal file"),
    plot: Optional[Path] = typer.Option(None, "--plot", help="PNG file with the first mode shapes on the deck"),
) -> None:
    """Print the bridge's natural frequencies with a description of each mode."""
    from rich.console import Console
    from rich.table import Table

    from vbident.bridge import write_modal_npz
    from vbident.bridge.modal import describe_modes
    from vbident.scenario import load_bridge

    for opt, value, suffix in (("-o/--output", output, ".npz"), ("--plot", plot, ".png")):
        if value is not None and value.suffix.lower() != suffix:
            _fail(f"{opt}: {str(value)!r} should end in {suffix}")
        if value is not None and not value.parent.is_dir():
            _fail(f"{opt}: the folder {str(value.parent)!r} does not exist")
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
        write_modal_npz(output, bridge)
        typer.echo(f"wrote {output}")
    if plot is not None:
        from vbident.plots import plot_mode_shapes
        plot_mode_shapes(plot, bridge, desc)
        typer.echo(f"wrote {plot}")
    typer.echo(f"bridge ready in {elapsed:.2f} s")


@app.command()
@_input_errors
def demo() -> None:
    """Simulate the Yang & Yau benchmark; print peak deflection and dynamic amplification."""
    from rich.console import Console
    from rich.table import Table

    from vbident.scenario import load_scenario

    t0 = time.perf_counter()
    with resources.as_file(resources.files("vbident") / "examples" / "yang_yau.toml") as path:
        built = load_scenario(path)
    result = built.crossing().simulate()
    v = built.vehicles[0]
    bridge = built.bridge
    weight = v.gross_weight()
    static = bridge.static_midspan_deflection(weight)
    peak = float(-result.response("mid_d").min())
    acc = float(np.abs(result.vehicle_accelerations[0, 0]).max())
    table = Table(title="Yang & Yau sprung mass on a 25 m simply supported beam, 100 km/h")
    table.add_column("quantity")
    table.add_column("vbident", justify="right")
    table.add_column("reference", justify="right")
    table.add_row("peak midspan deflection (m)", f"{peak:.4e}", "2.407e-03")
    table.add_row("static midspan deflection M g L^3/48EI (m)", f"{static:.4e}", "2.206e-03")
    table.add_row("dynamic amplification", f"{peak / static:.4f}", "1.091")
    table.add_row("vehicle peak acceleration (m/s^2)", f"{acc:.4f}", "0.148")
    f = result.contact_forces[0, 0]
    table.add_row("contact force range (kN)", f"{f.min() / 1e3:.2f} .. {f.max() / 1e3:.2f}", "55.59 .. 57.26")
    Console().print(table)
    typer.echo(f"{len(result.time)} steps of {built.spec.simulation.dt:g} s in {time.perf_counter() - t0:.2f} s")


def main() -> None:
    """Console entry point."""
    try:
        app()
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        sys.exit(130)


if __name__ == "__main__":
    main()
