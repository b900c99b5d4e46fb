"""The ``odad`` command line: thin wrappers over scenario, campaign and figures.

Heavy imports (pandas, matplotlib, scipy) happen inside the commands that need them so
that ``odad --help`` and ``odad validate`` start quickly.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer
from typer.core import TyperArgument, TyperCommand

import odad


class _Command(TyperCommand):
    """A command whose help names its arguments plainly: ``SCENARIO``, ``DIR...`` in the usage
    line (not typer's ``{SCENARIO}``) and no Python type beside them in the list."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        for p in self.params:
            if isinstance(p, TyperArgument):
                p.display_type_rich = lambda ctx: None
                plain = p.display_name_raw + ("..." if p.nargs != 1 else "")
                p.get_usage_pieces = (lambda ctx, t=plain if p.required else f"[{plain}]": [t])


app = typer.Typer(
    name="odad",
    help=(
        "Monte-Carlo campaigns for orbit and attitude determination of small satellites.\n\n"
        "Write a YAML scenario (orbit, sensors, filter, campaign), check it with "
        "'odad validate', run it with 'odad run'. Results land in results/<name>/ as "
        "parquet tables, a manifest and figures."
    ),
    no_args_is_help=True,
    add_completion=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # plain help: wrapped at word boundaries, never cut (rich truncates long words)
    context_settings={"help_option_names": ["-h", "--help"]},
)


def bundled_scenarios() -> Path:
    """The folder of the scenarios shipped with odad (package data)."""
    import importlib.resources

    return Path(str(importlib.resources.files("odad") / "data" / "scenarios"))

EXIT_USER_ERROR = 2

SetOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        metavar="<path=value>",
        help="Override a scenario field: dotted.path=value (YAML value), e.g. "
        "--set sensors.magnetometer.noise_nT=50. Repeatable; validated like the file.",
    ),
]


NoReportOpt = Annotated[
    bool, typer.Option("--no-report", help="Skip the HTML report (write it later with 'odad report DIR').")
]


def _err(msg: str) -> None:
    typer.echo(msg, err=True)


def _os_error(exc: OSError) -> str:
    """``path: reason`` of a file-system error (what the user can act on, no traceback)."""
    where = exc.filename if exc.filename is not None else ""
    return f"{where}: {exc.strerror or exc}" if where else str(exc.strerror or exc)


def _load(path: Path, overrides: list[str] | None):
    from odad.scenario import ScenarioError, load_scenario

    try:
        s = load_scenario(path, overrides or [])
    except ScenarioError as exc:
        for p in exc.problems:
            _err(p.format())
        n = len(exc.problems)
        _err(f"{path}: {n} problem{'s' if n != 1 else ''}; nothing was run")
        raise typer.Exit(EXIT_USER_ERROR) from None
    for note in s.notes:
        _err(f"note: {note}")
    for w in s.plausibility_warnings():
        _err(f"warning: {w}")
    return s


def _overrides(set_: list[str] | None, runs: int | None, seed: int | None) -> list[str]:
    """--set assignments plus the --runs / --seed shorthands, validated like the file."""
    out = list(set_ or [])
    if runs is not None:
        out.append(f"campaign.runs={runs}")
    if seed is not None:
        out.append(f"campaign.seed={seed}")
    return out


def _version(value: bool) -> None:
    if value:
        typer.echo(f"odad {odad.__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version.")
    ] = False,
) -> None:
    pass


@app.command(cls=_Command)
def validate(
    scenarios: Annotated[list[Path], typer.Argument(help="Scenario YAML files.", metavar="SCENARIO")],
    set_: SetOpt = None,
    resolved: Annotated[bool, typer.Option(
        "--resolved", help="Print the scenario with every default filled in (YAML) instead.")] = False,
    estimate: Annotated[bool, typer.Option(
        help="Time a short probe of each scenario (≈ 0.5 s) and print the campaign's estimated "
             "run time on this machine.")] = True,
    jobs: Annotated[
        int | None, typer.Option("--jobs", "-j", help="Workers the estimate assumes (default: all cores).")
    ] = None,
) -> None:
    """Check scenarios: a one-line summary each with the trial-steps and an estimated run time
    (exit 0), or every problem (exit 2 if any file has one; every file is checked)."""
    failed = 0
    for scenario in scenarios:
        try:
            s = _load(scenario, set_)
        except typer.Exit:
            failed += 1
            continue
        if resolved:
            from odad.scenario import dump_resolved

            typer.echo(dump_resolved(s), nl=False)
            continue
        typer.echo(f"{scenario}: ok — {summary_line(s)}")
        if estimate:
            typer.echo(f"  {estimate_line(s, jobs)}")
    if failed:
        raise typer.Exit(EXIT_USER_ERROR)


@app.command("list", cls=_Command)
def list_cmd() -> None:
    """The scenarios bundled with odad, with their descriptions (copy one with 'odad init')."""
    for path in sorted(bundled_scenarios().glob("*.yaml")):
        head = []  # the file's opening comment, up to its first sentence's end
        for ln in path.read_text().splitlines():
            if not ln.startswith("#") or not ln.strip("# "):
                break
            head.append(ln.lstrip("#").strip())
        text = " ".join(head)
        cut = text.find(". ")
        typer.echo(f"{path.stem:22s} {text[: cut + 1] if cut >= 0 else text}")


@app.command(cls=_Command)
def init(
    name: Annotated[str, typer.Argument(
        metavar="NAME", help="Name of the new scenario (its file is NAME.yaml).")],
    from_: Annotated[str, typer.Option(
        "--from", metavar="<scenario>",
        help="A bundled scenario's name (see 'odad list') or a scenario file.")] = "mag-od-ekf",
    out: Annotated[Path | None, typer.Option(help="File to write (default NAME.yaml).")] = None,
    force: Annotated[bool, typer.Option(help="Replace an existing file.")] = False,
) -> None:
    """Write a commented copy of a scenario to edit, with its name set to NAME."""
    import re

    src = Path(from_)
    if not src.is_file():
        src = bundled_scenarios() / f"{from_}.yaml"
    if not src.is_file():
        known = ", ".join(p.stem for p in sorted(bundled_scenarios().glob("*.yaml")))
        _err(f"--from: no scenario file or bundled scenario {from_!r} (bundled: {known})")
        raise typer.Exit(EXIT_USER_ERROR)
    dest = out or Path(f"{name}.yaml")
    if dest.exists() and not force:
        _err(f"{dest}: exists; pass --force to replace it")
        raise typer.Exit(EXIT_USER_ERROR)
    text, n = re.subn(r"^name:(\s*)\S+", lambda m: f"name:{m.group(1)}{name}", src.read_text(),
                      count=1, flags=re.M)
    if not n:
        text = f"name: {name}\n" + text
    try:
        dest.write_text(text)
    except OSError as exc:
        _err(f"{dest}: cannot write ({exc.strerror})")
        raise typer.Exit(EXIT_USER_ERROR) from None
    s = _load(dest, None)  # the copy is valid (its name is the one rule that could break)
    typer.echo(f"{dest}: written from {src.name} — {summary_line(s)}")


def summary_line(s) -> str:
    sensors = [k for k, v in s.sensors.model_dump().items() if v is not None]
    if s.formation is not None:
        sensors = _formation_sensors(s)
    elif s.vision is not None:
        sensors = [_camera_text(s, _separation_text(s))]
    return (
        f"'{s.name}', {s.orbit.kind} orbit, {s.duration_s() / 3600:.2f} h at {s.step_s:g} s, "
        f"filter {s.filter.kind}, sensors {', '.join(sensors) or 'none'}, "
        f"{s.campaign.runs} runs × {round(s.duration_s() / s.step_s):,} steps, seed {s.campaign.seed}"
    )


def _separation_text(s) -> str:
    fm = s.formation
    if fm.deputy.hill is not None:
        return f"{sum(c * c for c in fm.deputy.hill.position_m) ** 0.5:g} m"
    return f"{fm.range_m:g} m {fm.separation}"


def _camera_text(s, where: str) -> str:
    b = s.vision.beacons
    n = getattr(b, "count", None) or len(getattr(b, "positions_m", ()))
    return f"camera to {n} beacons ({getattr(b, 'layout', 'listed')}) at {where}"


def _formation_sensors(s) -> list[str]:
    """What the formation filter uses: each satellite's sensors, the camera, or the
    relative-position sensor (formation-relative-only)."""
    out = []
    if getattr(type(s.filter), "uses_member_sensors", True):
        for name in ("chief", "deputy"):
            block = getattr(s.formation, name).sensors
            got = [k for k, v in block.model_dump().items() if v is not None] if block is not None else []
            if got:
                out.append(f"{name} {'+'.join(got)}")
        if s.vision is not None:
            out.append(_camera_text(s, _separation_text(s)))
    rp = s.formation.relative_position
    if rp is not None:
        out.append(f"relative position ({rp.noise_m:g} m, {rp.rate_hz:g} Hz) at {_separation_text(s)}")
    return out


def estimate_line(s, jobs: int | None) -> str:
    """The campaign's trial-steps and its estimated wall time from a timed probe."""
    from odad.campaign.estimate import duration_text, estimate_run

    e = estimate_run(s, jobs)
    total = s.campaign.runs * round(s.duration_s() / s.step_s)
    if e is None:
        return (f"{total:,} trial-steps of {s.step_s:g} s: no estimate (a trial records more than "
                f"2 million output rows; see campaign.output_step_s)")
    path = "compiled kernels" if e.compiled else "numpy"
    jobs_s = f"{e.jobs} job{'s' if e.jobs != 1 else ''}"
    trials_s = f"{e.probe_trials} trial{'s' if e.probe_trials != 1 else ''}"
    return (f"{total:,} trial-steps of {s.step_s:g} s: estimated {duration_text(e.wall_s)} on {jobs_s} "
            f"({path}; probe: {trials_s} × {e.probe_steps:,} steps at {e.rate:,.0f} trial-steps/s per job)")


@app.command(cls=_Command)
def run(
    scenario: Annotated[Path, typer.Argument(metavar="SCENARIO", help="Scenario YAML file.")],
    runs: Annotated[int | None, typer.Option(help="Number of trials (overrides campaign.runs).")] = None,
    seed: Annotated[int | None, typer.Option(help="Campaign seed (overrides campaign.seed).")] = None,
    jobs: Annotated[
        int | None, typer.Option("--jobs", "-j", help="Worker processes (default: all cores).")
    ] = None,
    chunk_size: Annotated[
        int | None, typer.Option(help="Trials per batched chunk (default: automatic).")
    ] = None,
    out: Annotated[Path | None, typer.Option(help="Results directory (default results/<name>).")] = None,
    set_: SetOpt = None,
    resume: Annotated[bool, typer.Option(help="Continue an interrupted campaign in --out.")] = False,
    force: Annotated[bool, typer.Option(help="Replace a non-empty results directory.")] = False,
    backend: Annotated[str, typer.Option(
        metavar="[local|threads|loky|dask]",
        help="local (threads of this process when the filter runs compiled, else local processes), "
             "threads, loky (local processes) or dask. The tables do not depend on it.")] = "local",
    scheduler: Annotated[str | None, typer.Option(
        metavar="<address>", help="Dask scheduler address, tcp://HOST:PORT.")] = None,
    no_figures: Annotated[bool, typer.Option("--no-figures", help="Skip the PNG figures.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
    no_report: NoReportOpt = False,
) -> None:
    """Run a Monte-Carlo campaign and write parquet tables, figures and a manifest."""
    overrides = _overrides(set_, runs, seed)
    s = _load(scenario, overrides)
    if jobs is not None and jobs < 1:
        _err(f"--jobs: must be ≥ 1 (got {jobs})")
        raise typer.Exit(EXIT_USER_ERROR)
    if chunk_size is not None and chunk_size < 1:
        _err(f"--chunk-size: must be ≥ 1 (got {chunk_size})")
        raise typer.Exit(EXIT_USER_ERROR)
    from odad.campaign.engine import BACKENDS, CampaignError, run_campaign

    if backend not in BACKENDS:
        _err(f"--backend: must be one of {', '.join(BACKENDS)} (got {backend!r})")
        raise typer.Exit(EXIT_USER_ERROR)
    out_dir = out or Path("results") / s.name

    try:
        with _progress(quiet, f"{s.name}: {s.campaign.runs} trials") as cb:
            res = run_campaign(
                s,
                out_dir,
                jobs=jobs,
                chunk_size=chunk_size,
                backend=backend,
                scheduler=scheduler,
                resume=resume,
                force=force,
                progress=cb,
                figures=None if no_figures else _figure_makers(),
            )
    except CampaignError as exc:
        _err(f"error: {exc}")
        raise typer.Exit(EXIT_USER_ERROR) from None
    except OSError as exc:  # --out is a file, not writable, the disk is full …: one line
        _err(f"error: {_os_error(exc)}")
        raise typer.Exit(EXIT_USER_ERROR) from None
    except KeyboardInterrupt:
        import shlex

        cmd = ["odad", "run", str(scenario), *(a for o in overrides for a in ("--set", o))]
        for opt, val in (("--jobs", jobs), ("--chunk-size", chunk_size), ("--scheduler", scheduler)):
            if val is not None:
                cmd += [opt, str(val)]
        if backend != "local":
            cmd += ["--backend", backend]
        cmd += ["--out", str(out_dir), *(["--no-figures"] if no_figures else []), "--resume"]
        _err(
            f"\ninterrupted; finished chunks are kept in {out_dir}/chunks. Resume with:\n  {shlex.join(cmd)}"
        )
        raise typer.Exit(130) from None
    print_summary(res)
    if not no_report:
        _write_report(res.out_dir, source=scenario, overrides=overrides)


@app.command(cls=_Command)
def rerun(
    results: Annotated[Path, typer.Argument(metavar="RESULTS", help="Results directory of a campaign.")],
    trial: Annotated[int, typer.Option(help="Trial index to re-run.")],
    no_figures: Annotated[bool, typer.Option("--no-figures", help="Skip the PNG figure.")] = False,
) -> None:
    """Re-run one trial and write its per-step record to RESULTS/trials/K.parquet and K.png."""
    from odad.campaign.engine import CampaignError
    from odad.campaign.rerun import rerun_trial

    resolved = results / "scenario.resolved.yaml"
    s = _load(resolved, None) if resolved.is_file() else None
    try:
        res = rerun_trial(results, trial, scenario=s, figures=None if no_figures else _figure_makers())
    except CampaignError as exc:
        _err(f"error: {exc}")
        raise typer.Exit(EXIT_USER_ERROR) from None
    except OSError as exc:  # --out is a file, not writable, the disk is full …: one line
        _err(f"error: {_os_error(exc)}")
        raise typer.Exit(EXIT_USER_ERROR) from None
    r = res.runs_row
    state = f"diverged at {r['diverged_t_s']:g} s ({r['diverged_reason']})" if r["diverged"] else "converged"
    import re

    rms = [k for k in r if "_rms_" in k and not re.search(r"_[a-z]_rms_", k) and not k.startswith("snapshot")]
    typer.echo(f"trial {trial}: {state}; " + ", ".join(f"{k} {r[k]:.4g}" for k in rms)
               + f", nees_mean {r['nees_mean']:.3g}")
    if res.mismatches is None:
        typer.echo("(no runs.parquet to compare with)")
    elif res.mismatches:
        _err(f"warning: differs from the campaign's runs.parquet in {', '.join(res.mismatches)}")
    else:
        typer.echo("identical to the campaign's runs.parquet row")
    for p in (res.parquet, res.figure):
        if p is not None:
            typer.echo(f"wrote {p}")


def _figure_makers():
    from odad.report import figure_makers

    return figure_makers()


class _progress:
    """A rich progress bar over trial-steps (or nothing with --quiet)."""

    def __init__(self, quiet: bool, label: str):
        self.quiet, self.label = quiet, label

    def __enter__(self):
        if self.quiet or not sys.stderr.isatty() and not _force_progress():
            return None
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        self.p = Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            TextColumn("{task.percentage:>5.1f}%"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            transient=False,
        )
        self.p.start()
        self.task = self.p.add_task(self.label, total=None)

        def cb(done: int, total: int) -> None:
            self.p.update(self.task, completed=done, total=total)

        return cb

    def __exit__(self, *exc):
        if getattr(self, "p", None) is not None:
            self.p.stop()


def _force_progress() -> bool:
    import os

    return os.environ.get("ODAD_PROGRESS") == "1"


def print_summary(res) -> None:
    from rich.console import Console
    from rich.table import Table

    runs, m = res.runs, res.manifest
    ok = runs[~runs["diverged"]]
    t = Table(title=f"{m['name']} — steady-state RMS over {len(ok)} of {len(runs)} trials")
    for c in ("quantity", "median", "mean", "p95", "min", "max"):
        t.add_column(c, justify="right" if c != "quantity" else "left")
    for col in [
        c for c in runs.columns if c.endswith(("_rms_km", "_rms_m_s", "_rms_deg", "_rms_deg_h", "_rms_m"))
    ] + ["nees_mean"]:
        if col not in runs:
            continue
        v = ok[col].to_numpy(dtype=float)
        if not len(v):
            t.add_row(col, *["—"] * 5)
            continue
        import numpy as np

        t.add_row(
            col, *(f"{x:.4g}" for x in (np.median(v), v.mean(), np.percentile(v, 95), v.min(), v.max()))
        )
    con = Console(stderr=False)
    con.print(t)
    rate = m.get("trial_steps_per_s")
    con.print(
        f"diverged: {m['diverged']}   wall: {m['wall_s']:.1f} s   "
        f"trial-steps/s: {rate:,.0f}   jobs: {m['jobs']}   chunk: {m['chunk_size']}"
        if rate
        else f"diverged: {m['diverged']}   (nothing new was run)"
    )
    files = ["manifest.json", "runs.parquet", "timeseries.parquet"]
    files += [f.name + "/" for f in (res.out_dir / "figures",) if f.is_dir() and any(f.iterdir())]
    files += [n for n in ("report.html",) if (res.out_dir / n).is_file()]
    con.print(f"results: {res.out_dir}/ ({', '.join(files)})")


@app.command(cls=_Command)
def sweep(
    scenario: Annotated[Path, typer.Argument(
        metavar="SCENARIO", help="Scenario YAML file (its sweep: block, if any, is used).")],
    param: Annotated[
        list[str] | None,
        typer.Option(
            "--param",
            "-p",
            metavar="<path=values>",
            help="A swept field: dotted.path=VALUES, VALUES a comma list (YAML scalars, e.g. ekf,ukf), "
            "start:stop:num (linear, inclusive) or log:start:stop:num (geometric). Repeatable; the grid is "
            "the Cartesian product; replaces a sweep: block entry of the same path.",
        ),
    ] = None,
    runs: Annotated[int | None, typer.Option(help="Trials per cell (overrides campaign.runs).")] = None,
    seed: Annotated[int | None, typer.Option(help="Campaign seed, the same in every cell.")] = None,
    jobs: Annotated[
        int | None, typer.Option("--jobs", "-j", help="Worker processes (default: all cores).")
    ] = None,
    out: Annotated[
        Path | None, typer.Option(help="Results directory (default results/<name>-sweep).")
    ] = None,
    set_: SetOpt = None,
    force: Annotated[bool, typer.Option(help="Replace a non-empty results directory.")] = False,
    resume: Annotated[bool, typer.Option(
        help="Continue an interrupted sweep in --out: finished cells are kept, unfinished ones "
             "resumed, missing ones run.")] = False,
    no_figures: Annotated[bool, typer.Option("--no-figures", help="Skip the PNG figures.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress lines.")] = False,
    no_report: NoReportOpt = False,
) -> None:
    """Run one campaign per cell of a grid over scenario fields; write sweep.parquet, figures, sweep.json."""
    from odad.scenario import ScenarioError, plan_sweep

    overrides = _overrides(set_, runs, seed)
    if jobs is not None and jobs < 1:
        _err(f"--jobs: must be ≥ 1 (got {jobs})")
        raise typer.Exit(EXIT_USER_ERROR)
    try:
        plan = plan_sweep(scenario, overrides, param or [])
    except ScenarioError as exc:
        for p in exc.problems:
            _err(p.format())
        n = len(exc.problems)
        _err(f"{scenario}: {n} problem{'s' if n != 1 else ''}; nothing was run")
        raise typer.Exit(EXIT_USER_ERROR) from None
    from odad.campaign.engine import CampaignError
    from odad.campaign.sweep import ConsoleReporter, run_sweep, summary_table

    out_dir = out or Path("results") / f"{plan.base.name}-sweep"
    shape = " × ".join(f"{len(a.values)} {a.path}" for a in plan.axes)
    if not quiet:
        _err(f"{len(plan.cells)} cells ({shape}) of {plan.base.campaign.runs} trials → {out_dir}")
    try:
        reporter = ConsoleReporter(quiet=quiet)
        res = run_sweep(plan, out_dir, jobs=jobs, force=force, resume=resume, reporter=reporter,
                        figures=None if no_figures else _figure_makers())
    except CampaignError as exc:
        _err(f"error: {exc}")
        raise typer.Exit(EXIT_USER_ERROR) from None
    except OSError as exc:  # --out is a file, not writable, the disk is full …: one line
        _err(f"error: {_os_error(exc)}")
        raise typer.Exit(EXIT_USER_ERROR) from None
    except KeyboardInterrupt:
        _err(f"\ninterrupted; the finished cells are in {out_dir}/cells (no sweep.json written); "
             "run the same command with --resume to continue")
        raise typer.Exit(130) from None
    from rich.console import Console

    con = Console()
    if not con.is_terminal:  # a file or a pipe: room for the whole table
        con = Console(width=160)
    con.print(summary_table(res))
    files = "sweep.parquet, sweep.json, figures/, cells/"
    con.print(f"wall: {res.manifest['wall_s']:.1f} s   results: {out_dir}/ ({files})", soft_wrap=True)
    if not no_report:
        _write_report(out_dir, source=scenario, overrides=overrides)


@app.command(cls=_Command)
def observability(
    scenario: Annotated[
        Path, typer.Argument(
            metavar="SCENARIO", help="Scenario YAML file (its filter and sensors set the problem).")
    ],
    window_s: Annotated[
        float, typer.Option("--window-s", help="Window length of each local observability matrix, seconds.")
    ] = 600.0,
    stride_s: Annotated[
        float | None,
        typer.Option("--stride-s", help="Step between window starts, seconds (default window/10)."),
    ] = None,
    duration_s: Annotated[
        float | None,
        typer.Option("--duration-s", help="Analyse only the first seconds of the scenario (default: all)."),
    ] = None,
    out: Annotated[
        Path | None, typer.Option(help="Output directory (default results/<name>-observability).")
    ] = None,
    reference: Annotated[
        str,
        typer.Option(metavar="[model|truth]",
                     help="model: the filter model restarted at the truth of each window start (default); "
                          "truth: linearised at every truth sample."),
    ] = "model",
    rtol: Annotated[
        float | None,
        typer.Option(help="Relative rank tolerance (default s_1·max(rows, n)·eps, as "
                          "numpy.linalg.matrix_rank)."),
    ] = None,
    set_: SetOpt = None,
    no_figures: Annotated[bool, typer.Option("--no-figures", help="Skip the PNG figures.")] = False,
) -> None:
    """Observability along the nominal orbit from the filter's own models: condition number, rank
    and weakest state combination of the whitened, σ-scaled stacked H·Φ over sliding windows.

    Writes observability.parquet (one row per window), observability.json and
    figures/observability_{condition,spectrum}.png; prints a summary.
    """
    s = _load(scenario, set_)
    from odad.campaign.observability import ObservabilityError, run_observability

    out_dir = out or Path("results") / f"{s.name}-observability"
    try:
        df = run_observability(s, window_s, out_dir, stride_s=stride_s, reference=reference, rtol=rtol,
                               figures=None if no_figures else _figure_makers(), duration_s=duration_s)
    except ObservabilityError as exc:
        _err(f"error: {exc}")
        raise typer.Exit(EXIT_USER_ERROR) from None
    summary = json.loads((out_dir / "observability.json").read_text())["summary"]
    typer.echo(observability_summary(s.name, window_s, df, summary))
    typer.echo(f"results: {out_dir}/ (observability.parquet, observability.json, figures/)")


def observability_summary(name: str, window_s: float, df, summary: dict) -> str:
    """The lines `odad observability` prints."""
    import numpy as np

    n = int(df["rank"].max()) if summary["rank_deficient_fraction"] < 1 else None
    lines = [f"{name}: {summary['windows']} windows of {window_s:g} s"]
    if summary["rank_deficient_fraction"] > 0:
        lines.append(f"  rank-deficient in {100 * summary['rank_deficient_fraction']:.0f} % of the windows "
                     f"(rank {summary['rank_min']}–{summary['rank_max']}; condition number ∞ there)")
    if n is not None:
        lines.append(f"  condition number: median {summary['condition_median']:.3g}, "
                     f"range {summary['condition_min']:.3g} – {summary['condition_max']:.3g}")
    top = list(summary["weakest_dominant_share"].items())[:3]
    lines.append("  weakest direction, largest component: "
                 + ", ".join(f"{k} {100 * v:.0f} %" for k, v in top))
    worst = df.iloc[int(np.argmax(df["condition_number"].to_numpy()))]
    lines.append(f"  weakest window at t = {worst['t_s']:g} s: {worst['weakest_direction']}")
    return "\n".join(lines)


@app.command(cls=_Command)
def schema(
    out: Annotated[Path | None, typer.Option(help="Write to this file instead of stdout.")] = None,
) -> None:
    """Print the JSON schema of the scenario format (for editor completion)."""
    from odad.scenario import json_schema

    text = json.dumps(json_schema(), indent=2)
    if out:
        try:
            out.write_text(text + "\n")
        except OSError as exc:
            _err(f"--out: {_os_error(exc)}")
            raise typer.Exit(EXIT_USER_ERROR) from None
    else:
        typer.echo(text)


# --------------------------------------------------------------------------- reports (odad.report)


def _write_report(out_dir: Path, **kw) -> None:
    """The report at the end of run / sweep: a failure warns, the results are complete anyway."""
    from odad.report.html import write_report

    try:
        typer.echo(f"report: {write_report(out_dir, **kw)}")
    except Exception as exc:  # the campaign itself succeeded: its results are on disk
        _err(f"warning: no report written ({type(exc).__name__}: {exc}); retry with: odad report {out_dir}")


@app.command("report", cls=_Command)
def report_cmd(
    results: Annotated[Path, typer.Argument(
        metavar="RESULTS", help="Results directory of a campaign or a sweep.")],
    scenario: Annotated[
        Path | None,
        typer.Option("--scenario", help="Also list the fields that differ from this scenario file."),
    ] = None,
) -> None:
    """Write RESULTS/report.html: one self-contained page (figures embedded); a sweep's cells get theirs."""
    from odad.report.html import write_report
    from odad.report.results import ReportError

    try:
        path = write_report(results, source=scenario)
    except ReportError as exc:
        _err(f"error: {exc}")
        raise typer.Exit(EXIT_USER_ERROR) from None
    typer.echo(f"wrote {path} ({path.stat().st_size / 1024:,.0f} KiB)")


@app.command("compare", cls=_Command)
def compare_cmd(
    dirs: Annotated[list[Path], typer.Argument(
        metavar="DIR", help="Campaign directories; the first is the reference A.")],
    out: Annotated[
        Path | None, typer.Option(help="Also write DIR/report.html, DIR/figures/ and DIR/compare.parquet.")
    ] = None,
    all_metrics: Annotated[
        bool, typer.Option("--all-metrics", help="Every metric in the terminal, not only the headline ones.")
    ] = False,
) -> None:
    """Campaigns of one estimator family side by side; paired by trial when their seeds match."""
    from rich.console import Console

    from odad.report.compare import compare, print_comparison
    from odad.report.results import ReportError

    try:
        cmp = compare(dirs)
    except ReportError as exc:
        _err(f"error: {exc}")
        raise typer.Exit(EXIT_USER_ERROR) from None
    con = Console()
    if not con.is_terminal:
        con = Console(width=160)
    print_comparison(cmp, con, all_metrics=all_metrics)
    if out is not None:
        from odad.report.html import compare_report

        typer.echo(f"wrote {compare_report(cmp, out)}")


@app.command(cls=_Command)
def figures(
    quick: Annotated[bool, typer.Option(help="Fewer trials / shorter spans (as CI runs them).")] = False,
    check: Annotated[bool, typer.Option(help="Exit 1 if any accuracy band is missed.")] = False,
    out: Annotated[Path, typer.Option(help="Where figures and their campaigns go.")] = Path(
        "results/figures"
    ),
    only: Annotated[list[str] | None, typer.Option(
        metavar="<figure>", help="Only these figure names (repeatable).")] = None,
    jobs: Annotated[
        int | None,
        typer.Option(
            "--jobs",
            "-j",
            help="Worker processes (default: all cores). With --quick: campaigns run side by "
            "side, each in one process.",
        ),
    ] = None,
    list_: Annotated[bool, typer.Option("--list", help="List the registered figures and exit.")] = False,
) -> None:
    """Regenerate the registered reproducible figures and check their accuracy bands."""
    from odad.report import figures as registry

    if list_:
        for f in registry.FIGURES.values():
            typer.echo(f"{f.name}: {f.title}")
        return
    names = only or list(registry.FIGURES)
    unknown = [n for n in names if n not in registry.FIGURES]
    if unknown:
        _err(f"--only: unknown figure {unknown[0]!r}; known: {', '.join(registry.FIGURES)}")
        raise typer.Exit(EXIT_USER_ERROR)
    if jobs is not None and jobs < 1:
        _err(f"--jobs: must be ≥ 1 (got {jobs})")
        raise typer.Exit(EXIT_USER_ERROR)
    import time

    if quick:
        # small batches: each campaign in one process (one chunk), --jobs campaigns side by side
        from odad.campaign.engine import default_jobs

        t0 = time.perf_counter()
        registry.run_campaigns(
            registry.campaigns_of(names, quick),
            out,
            jobs or default_jobs(),
            report=lambda name, wall: typer.echo(f"       campaign {name}: {wall:.0f} s"),
        )
        typer.echo(f"       campaigns: {time.perf_counter() - t0:.0f} s wall")
    failed = 0
    for n in names:
        t0 = time.perf_counter()
        report = registry.FIGURES[n].build(out, quick=quick, jobs=jobs)
        for b in report.bands:
            mark = ("ok  " if b.met else "MISS") if b.required else ("info" if b.met else "miss")
            typer.echo(f"[{mark}] {n}: {b.describe()}")
            failed += not b.ok
        typer.echo(f"       {n}: {report.image} ({time.perf_counter() - t0:.0f} s)")
    if check and failed:
        _err(f"{failed} accuracy band{'s' if failed != 1 else ''} missed")
        raise typer.Exit(1)


if __name__ == "__main__":  # pragma: no cover
    app()
