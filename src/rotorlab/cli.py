"""The ``rotorlab`` command.

``rotorlab run SCENARIO_OR_BUILTIN --out DIR [--seed N] [--batch N]`` writes into DIR:
``scenario.toml`` (resolved), ``log.nc``, ``metrics.json``, ``metrics.csv`` and the PNG plots.
``rotorlab list`` shows vehicle presets and built-in scenarios; ``rotorlab bench`` measures
the engine's speed. A user mistake gives one readable line and exit code 2, never a traceback.
"""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path
from typing import Any

import click

from rotorlab.experiments.scenario import ScenarioError
from rotorlab.vehicles.model import VehicleError

USER_ERRORS = (ScenarioError, VehicleError, ValueError)


def _fail(msg: str) -> None:
    click.echo(f"error: {msg}", err=True)
    sys.exit(2)


def _clean(obj: Any) -> Any:
    """JSON-safe: NaN/inf become null."""
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="rotorlab")
def main() -> None:
    """rotorlab — model, simulate, linearise and control N-rotor vehicles."""


@main.command("list")
def list_cmd() -> None:
    """List vehicle presets and built-in scenarios."""
    from rotorlab.experiments.scenario import list_builtin, load_scenario
    from rotorlab.vehicles.model import list_presets, load_vehicle

    click.echo("vehicle presets:")
    for name in list_presets():
        v = load_vehicle(name)
        click.echo(f"  {name:16s} N={v.n_rotors}  m={v.mass_kg:g} kg  {v.description}")
    click.echo("built-in scenarios:")
    for name in list_builtin():
        s = load_scenario(name)
        first = s.description.split(". ")[0].strip()
        click.echo(f"  {name:16s} {s.duration_s:g} s  {first}")


@main.command("run")
@click.argument("scenario")
@click.option(
    "--out",
    "out_dir",
    required=True,
    type=click.Path(file_okay=False),
    help="Output folder (created; existing files of a previous run are replaced).",
)
@click.option("--seed", type=int, default=None, help="Override the scenario seed.")
@click.option("--batch", type=int, default=None, help="Run N perturbed copies (batch.perturb).")
@click.option(
    "--engine",
    type=click.Choice(["compiled", "python"]),
    default="compiled",
    show_default=True,
    help="Compiled engine or the Python loop driver.",
)
@click.option("--no-plots", is_flag=True, help="Skip the PNG plots.")
def run_cmd(
    scenario: str, out_dir: str, seed: int | None, batch: int | None, engine: str, no_plots: bool
) -> None:
    """Run SCENARIO (a TOML file or a built-in name) and write its folder."""
    from rotorlab.experiments.metrics import per_run_table, summary
    from rotorlab.experiments.runner import simulate
    from rotorlab.experiments.scenario import dumps_toml, load_scenario

    try:
        scn = load_scenario(scenario)
        if seed is not None and seed < 0:
            raise ScenarioError(f"--seed: must be ≥ 0, got {seed}")
        if batch is not None and batch < 1:
            raise ScenarioError(f"--batch: must be ≥ 1, got {batch}")
        result = simulate(
            scn,
            seed=seed,
            batch=batch,
            engine=engine,  # type: ignore[arg-type]
            progress=sys.stderr.isatty(),
        )
    except USER_ERRORS as exc:
        _fail(str(exc))
        return
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "scenario.toml").write_text(dumps_toml(result.scenario))
    result.to_netcdf(out / "log.nc")
    summ = _clean(summary(result))
    (out / "metrics.json").write_text(json.dumps(summ, indent=2) + "\n")
    rows = per_run_table(result)
    with (out / "metrics.csv").open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    if not no_plots:
        from rotorlab.viz.plots import write_plots

        write_plots(result, out)
    m = summ["metrics"]
    click.echo(f"{result.scenario['name']}: {result.message}")
    click.echo(
        "  rmse x/y/z = {:.4g}/{:.4g}/{:.4g} m, rmse yaw = {:.4g} rad, saturated {:.4g} s".format(
            *(
                m[k] if m[k] is not None else float("nan")
                for k in ("rmse_x_m", "rmse_y_m", "rmse_z_m", "rmse_yaw_rad", "saturation_time_s")
            )
        )
    )
    click.echo(
        f"  wrote {out}/: scenario.toml log.nc metrics.json metrics.csv"
        + ("" if no_plots else " position.png attitude.png thrust.png")
    )
    if not result.ok:
        sys.exit(1)


@main.command("bench")
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
@click.option("--repeats", type=int, default=5, show_default=True, help="Timed repeats.")
@click.option("--batch-size", type=int, default=10_000, show_default=True)
@click.option("--quick", is_flag=True, help="Short runs (for smoke tests; numbers are noisier).")
def bench_cmd(as_json: bool, repeats: int, batch_size: int, quick: bool) -> None:
    """Measure P1 (single vehicle), P2 (batch) and P3 (compilation) of PERFORMANCE.md."""
    from rotorlab.bench import run_benchmarks

    try:
        res = run_benchmarks(repeats=repeats, batch_size=batch_size, quick=quick)
    except USER_ERRORS as exc:
        _fail(str(exc))
        return
    if as_json:
        click.echo(json.dumps(_clean(res), indent=2))
        return
    click.echo(f"{'what':38s} {'median':>14s} {'min':>14s} {'max':>14s}")
    for key, label in (
        ("single", "P1 single vehicle [steps/s]"),
        ("batch", f"P2 batch of {res['batch_size']} [vehicle-steps/s]"),
    ):
        st = res[f"{key}_stats"]
        click.echo(f"{label:38s} {st['median']:14,.0f} {st['min']:14,.0f} {st['max']:14,.0f}")
    click.echo(f"{'P3 first compile (fresh process) [s]':38s} {res['compile_s']:14.2f}")
    click.echo(f"{'P3 cached load (fresh process) [s]':38s} {res['cached_compile_s']:14.2f}")
    if res.get("rotorpy_steps_per_s") is not None:
        click.echo(f"{'rotorpy Environment.run [steps/s]':38s} {res['rotorpy_steps_per_s']:14,.0f}")
        click.echo(f"{'ratio P1 / rotorpy':38s} {res['ratio_vs_rotorpy']:14,.0f}")
    else:
        click.echo("rotorpy not installed (pip install 'rotorlab[bench]'): no peer ratio")


if __name__ == "__main__":  # pragma: no cover
    main()
