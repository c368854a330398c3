"""``python -m zisvfm_lite reproduce`` / ``merge`` / ``table`` / ``sweep``: the reproduction commands."""
from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import sys
from pathlib import Path

from ..config import BACKENDS, PROMPT_TYPES, PipelineConfig
from ..constants import PAPER_TAU
from .launcher import (ClusterOptions, LAUNCH_FILE, expand_launch_folders, is_launch_folder, launch_shards,
                       load_factory, parse_time_limit)
from .summary import merge_runs
from .records import read_json
from .run_checks import RunMismatchError
from .runner import METHODS, ON_ERROR, run_reproduction
from .sweep import TauSweepResult, best_tau, save_tau_sweep, tau_sweep
from .published import format_console, table_for_runs

DATASET_KINDS = ("ocid", "osd", "hiod", "folder", "bundled")

#: Errors of a command's input, printed as one sentence (``error: ...``, exit 2) instead of a traceback:
#: ValueError (RunMismatchError too), TypeError, OSError (FileNotFoundError...), RuntimeError (RunWriteError).
USER_ERRORS = (ValueError, TypeError, OSError, RuntimeError)


#: PipelineConfig fields that an option of ``reproduce`` sets: ``--set`` refuses them, naming the option.
CLI_OWNED = {"backend": "--backend", "tau": "--tau", "entropy_weighting": "--no-entropy-weighting",
             "prompt_type": "--prompt", "seed": "--seed",
             "point_prompts": "--method (zisvfm: with point prompts, zisvfm-: without)"}


def _parse_set(items) -> dict:
    """``--set KEY=VALUE`` items -> PipelineConfig overrides (VALUE read as JSON, else taken as text)."""
    overrides = {}
    fields = {f.name for f in dataclasses.fields(PipelineConfig)}
    for item in items or []:
        key, sep, value = item.partition("=")
        if sep and key in CLI_OWNED:
            raise ValueError(f"--set {item}: {key} is set by {CLI_OWNED[key]}; use that option instead of --set")
        if not sep or key not in fields:
            raise ValueError(f"--set: expected KEY=VALUE with KEY a PipelineConfig field ({sorted(fields)}), "
                             f"got {item!r}")
        overrides[key], is_json = _json_or_text(value)
        if not is_json:
            try:
                PipelineConfig(**{key: overrides[key]})
            except (TypeError, ValueError) as exc:
                raise ValueError(f"--set {item}: {exc}; VALUE is read as JSON and this is not valid JSON (e.g. "
                                 "--set 'amg_settings={\"points_per_side\": 16}', strings in double quotes "
                                 "inside)") from None
    return overrides


def _json_or_text(value: str) -> tuple[object, bool]:
    try:
        return json.loads(value), True
    except json.JSONDecodeError:
        return value, False


# ----------------------------------------------------------------------------------------------
# The cluster options of `reproduce` (launcher.py runs them)
# ----------------------------------------------------------------------------------------------

def _key_value(text: str) -> tuple[str, object]:
    key, sep, value = str(text).partition("=")
    if not sep or not key:
        raise ValueError(f"--slurm-param: expected KEY=VALUE (a submitit SlurmExecutor parameter), got {text!r}")
    return key.replace("-", "_"), _json_or_text(value)[0]


def add_launcher_arguments(parser) -> None:
    """The cluster options of ``reproduce`` (``--launcher slurm`` and what each task asks for).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The parser to add the option group to (changed in place).
    """
    group = parser.add_argument_group("cluster runs (--launcher slurm: the shards as a SLURM job array via submitit)")
    group.add_argument("--launcher", choices=("local", "slurm"), default="local",
                       help="local: run here, in this process (default); slurm: submit --shards N array tasks")
    group.add_argument("--shards", type=int, default=None, help="N, the number of array tasks (shard i/N each)")
    group.add_argument("--partition", default=None, help="SLURM partition")
    group.add_argument("--gpus-per-task", type=int, default=1, help="GPUs per array task (default 1)")
    group.add_argument("--cpus-per-task", type=int, default=None)
    group.add_argument("--mem-gb", type=float, default=None)
    group.add_argument("--time-limit", default="2:00:00",
                       help="per task: minutes or [D-]H:MM[:SS] (default 2:00:00); at the limit a task is "
                            "requeued and resumes")
    group.add_argument("--array-parallelism", type=int, default=None, help="at most this many tasks at once")
    group.add_argument("--slurm-param", action="append", default=[], metavar="KEY=VALUE",
                       help="any other submitit SlurmExecutor parameter, e.g. account=abc, qos=normal")
    group.add_argument("--slurm-setup", action="append", default=[], metavar="LINE",
                       help="a shell line run before each task, e.g. 'module load cuda'")
    group.add_argument("--wait", action=argparse.BooleanOptionalAction, default=False,
                       help="wait for the array, then merge (default: return after submitting)")


def launch_main(args, config: PipelineConfig, cluster: str = "slurm") -> int:
    """``reproduce --launcher slurm``: the parsed arguments -> :func:`launch_shards`; the exit status.

    Parameters
    ----------
    args : argparse.Namespace
        As ``reproduce_parser`` parses them (with :func:`add_launcher_arguments`' options).
    config : PipelineConfig
    cluster : {"slurm", "local"}, default "slurm"
        For :func:`launch_shards`.

    Returns
    -------
    int
        0 when complete (or submitted without ``--wait``), 1 when waited for and incomplete.
    """
    if args.launcher == "local":
        raise RunMismatchError(f"{args.out}: holds a cluster launch ({LAUNCH_FILE}); continue it with "
                               "--launcher slurm, or merge it with `python -m zisvfm_lite merge`")
    if args.shard not in (None, "0/1"):
        raise ValueError("--shard: not with --launcher slurm (each array task gets its own shard); use --shards N")
    stored = read_json(Path(args.out) / LAUNCH_FILE) if is_launch_folder(args.out) else {}
    n = args.shards if args.shards is not None else stored.get("n_shards")
    if n is None:
        raise ValueError("--shards: how many array tasks? (e.g. --shards 8)")
    options = ClusterOptions(partition=args.partition, gpus_per_task=args.gpus_per_task,
                             cpus_per_task=args.cpus_per_task, mem_gb=args.mem_gb,
                             time_limit_min=parse_time_limit(args.time_limit), array_parallelism=args.array_parallelism,
                             slurm_params=dict(_key_value(t) for t in args.slurm_param), setup=list(args.slurm_setup))
    result = launch_shards(args.dataset, args.root, args.method, args.out, n, config=config, limit=args.limit,
                           backends_factory=args.backends_factory, cluster=cluster, options=options, wait=args.wait,
                           plots=not args.no_plots, tau_sweep=args.tau_sweep, on_error=args.on_error,
                           allow_software_change=args.allow_software_change)
    return 0 if result["complete"] or (result["jobs"] and not args.wait) else 1


def reproduce_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m zisvfm_lite reproduce`` (launcher options included).

    Returns
    -------
    argparse.ArgumentParser
        The parser.
    """
    p = argparse.ArgumentParser(prog="python -m zisvfm_lite reproduce",
                                description="Run a method of the paper over a dataset (resumable, shardable). "
                                            "Re-running the same command resumes where it stopped.")
    p.add_argument("--dataset", required=True, choices=DATASET_KINDS)
    p.add_argument("--root", default=None, help="dataset folder (not needed for 'bundled')")
    p.add_argument("--method", required=True, choices=METHODS,
                   help="zisvfm; zisvfm- (no point prompts); sam-rgb / sam-depth (the SAM baselines)")
    p.add_argument("--backend", default="auto", choices=BACKENDS)
    p.add_argument("--out", required=True, help="run folder, e.g. runs/ocid-zisvfm")
    p.add_argument("--limit", type=int, default=None, help="only the first N frames")
    p.add_argument("--shard", default="0/1", help="I/N: this process does frames I, I+N, ... (I from 0)")
    p.add_argument("--tau", type=float, default=None, help=f"background similarity threshold (paper: {PAPER_TAU})")
    p.add_argument("--no-entropy-weighting", action="store_true", help="Table IV 'w/o': all heads weighted 1")
    p.add_argument("--prompt", choices=PROMPT_TYPES, default=None, help="Table V: kmedoids (paper), random, box")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="any other PipelineConfig field")
    p.add_argument("--tau-sweep", nargs="?", const="default", default=None, metavar="START:STOP:STEP",
                   help="zisvfm- only: the Fig. 9 sweep from the stored scores (default 0:1:0.01)")
    p.add_argument("--backends-factory", default=None, metavar="MODULE:FUNCTION",
                   help="plug in your own model roles: FUNCTION(config) returns a models.interfaces.Backends")
    p.add_argument("--on-error", choices=ON_ERROR, default="stop",
                   help="a frame that raises: stop the run (default), or skip it, recording it as failed with "
                        "the reason (counted in the summary, left out of the means)")
    p.add_argument("--allow-software-change", action="store_true",
                   help="continue a run whose stored frames were made with other package versions or another "
                        "version of the zisvfm_lite code (refused by default; run.json records the change)")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    add_launcher_arguments(p)  # --launcher {local,slurm} and the SLURM job array's options
    return p


def config_from_args(args) -> PipelineConfig:
    """The pipeline configuration that ``reproduce``'s options ask for.

    Parameters
    ----------
    args : argparse.Namespace
        As :func:`reproduce_parser` parses them (``--set``, ``--backend``, ``--tau``,
        ``--no-entropy-weighting``, ``--prompt``, ``--seed``).

    Returns
    -------
    PipelineConfig
        The defaults with those options applied.

    Raises
    ------
    ValueError
        If a ``--set`` item is not ``KEY=VALUE`` with KEY a PipelineConfig field.
    """
    options = {"backend": args.backend, "tau": args.tau, "prompt_type": args.prompt, "seed": args.seed,
               "entropy_weighting": False if args.no_entropy_weighting else None}
    return PipelineConfig(**_parse_set(args.set), **{k: v for k, v in options.items() if v is not None})


def _user_errors(main):
    """``main``, with a :data:`USER_ERRORS` printed as one sentence (exit status 2) instead of a traceback."""
    @functools.wraps(main)
    def run(argv=None) -> int:
        try:
            return main(argv)
        except USER_ERRORS as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    return run


@_user_errors
def reproduce_main(argv=None) -> int:
    """Entry point of ``reproduce``: run (or resume) a method over a dataset, or launch its shards.

    Parameters
    ----------
    argv : list of str, optional
        The command-line arguments; None reads ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status: 0 when every frame is recorded, 1 when the run is incomplete or every
        frame failed, 2 on bad input (the error is printed to stderr), 130 when interrupted
        (Ctrl-C: the recorded frames are kept); with ``--launcher slurm``, the launcher's.
    """
    parser = reproduce_parser()
    args = parser.parse_args(argv)
    try:
        config = config_from_args(args)
        if args.launcher == "slurm" or is_launch_folder(args.out):
            return launch_main(args, config)  # the shards as a SLURM job array (launcher.py)
        _refuse_cluster_options(parser, args)
        factory = load_factory(args.backends_factory)
        summary = run_reproduction(args.dataset, args.root, args.method, args.out, config=config,
                                   limit=args.limit, shard=args.shard, backends_factory=factory,
                                   progress=not args.no_progress, plots=not args.no_plots, verbose=True,
                                   taus=args.tau_sweep, on_error=args.on_error,
                                   allow_software_change=args.allow_software_change)
    except KeyboardInterrupt:
        print(f"\ninterrupted: the frames recorded so far in {args.out} are kept; run the same command again to "
              "resume", file=sys.stderr)
        return 130
    failed = f", {summary['n_failed']} of them failed" if summary.get("n_failed") else ""
    if summary["n_recorded"] and summary["n_failed"] == summary["n_recorded"]:
        print(f"error: all {summary['n_recorded']} recorded frames of {args.out} failed (first: index "
              f"{summary['failed'][0]['index']}, {summary['failed'][0]['error']}); no table was written: fix the "
              "cause, then run again with a new --out (failed frames stay recorded as failed)", file=sys.stderr)
        return 1
    written = "summary.json, summary.csv/.md/.tex" if summary["n_evaluated"] else "summary.json; no frame has labels"
    print(f"{summary['n_recorded']} of {summary['n_expected']} frames recorded{failed} in {args.out} ({written})")
    return 0 if summary["complete"] else 1


def _refuse_cluster_options(parser, args) -> None:
    """ValueError when an option of ``--launcher slurm`` is given to a local run (it would be ignored)."""
    given = [f"--{a.replace('_', '-')}" for a in ("shards", "partition", "gpus_per_task", "cpus_per_task", "mem_gb",
                                                  "time_limit", "array_parallelism", "slurm_param", "slurm_setup",
                                                  "wait")
             if getattr(args, a) != parser.get_default(a)]
    if given:
        raise ValueError(f"{given[0]}: only with --launcher slurm (a local run is one process); add --launcher "
                         "slurm, or split a local run with --shard I/N, one command per shard")


@_user_errors
def merge_main(argv=None) -> int:
    """Entry point of ``merge``: combine the shards of one run and check that every frame is there once.

    Parameters
    ----------
    argv : list of str, optional
        The command-line arguments; None reads ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status: 0 when merged, 1 when every frame failed, 2 on bad input (the error is
        printed to stderr).
    """
    p = argparse.ArgumentParser(prog="python -m zisvfm_lite merge",
                                description="Combine the shards of one reproduction run and check that every "
                                            "frame is there exactly once.")
    p.add_argument("runs", nargs="+", help="the shard folders, or one cluster launch folder (--launcher slurm)")
    p.add_argument("--out", default=None, help="folder for the merged summary, tables and plots")
    p.add_argument("--tau-sweep", nargs="?", const="default", default=None, metavar="START:STOP:STEP")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    runs, out = expand_launch_folders(args.runs, args.out)  # a launch folder: its shards, merged into it
    summary = merge_runs(runs, out=out, plots=not args.no_plots, taus=args.tau_sweep,
                         progress=not args.no_progress)
    if summary["n_recorded"] and summary["n_failed"] == summary["n_recorded"]:
        print(f"error: all {summary['n_recorded']} frames of the shards failed (reasons under 'failed' in "
              "summary.json); nothing to tabulate: fix the cause and run the shards again with new --out folders",
              file=sys.stderr)
        return 1
    print(f"merged {len(summary['run_dirs'])} shard(s): {summary['n_recorded']} frames, none missing or twice"
          + (f"; written to {out}" if out else ""))
    return 0


@_user_errors
def table_main(argv=None) -> int:
    """``python -m zisvfm_lite table RUN... --out PREFIX``: one table row per finished run.

    Parameters
    ----------
    argv : list of str, optional
        The command-line arguments; None reads ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status: 0 when the table was printed, 2 on bad input.
    """
    p = argparse.ArgumentParser(prog="python -m zisvfm_lite table")
    p.add_argument("runs", nargs="+", help="run or merged folders (each with summary.json)")
    p.add_argument("--out", default=None, help="prefix of the .csv/.md/.tex files")
    args = p.parse_args(argv)
    rows = table_for_runs(args.runs, args.out)
    print(format_console(rows))
    return 0


@_user_errors
def sweep_main(argv=None) -> int:
    """``python -m zisvfm_lite sweep RUN... [--taus START:STOP:STEP] --out DIR``.

    The Fig. 9 tau sweep over the stored scores of one zisvfm- run.

    Parameters
    ----------
    argv : list of str, optional
        The command-line arguments; None reads ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status: 0 when the sweep was written, 2 on bad input.
    """
    p = argparse.ArgumentParser(prog="python -m zisvfm_lite sweep")
    p.add_argument("runs", nargs="+", help="the folder(s) of one zisvfm- run (all shards)")
    p.add_argument("--taus", default="default")
    p.add_argument("--out", required=True)
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    sweep = tau_sweep(args.runs, args.taus, progress=not args.no_progress)
    paths = save_tau_sweep(sweep, args.out)
    result = TauSweepResult.from_stored(sweep)
    best = best_tau(result)
    print(f"tau sweep over {sweep['n_frames']} frames: best overlap F {100 * result[best]['overlap_f']:.1f} "
          f"at tau = {best:g}; written {', '.join(str(p) for p in paths.values())}")
    print(f"note: {sweep['note']}")
    return 0
