"""``python -m zisvfm_lite reproduce`` / ``merge`` (and ``python -m zisvfm_lite.reproduce table|sweep``)."""
from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import sys

from ..constants import PAPER_TAU
from ..pipeline import BACKENDS, PROMPT_TYPES, PipelineConfig
from .runner import METHODS, ON_ERROR, RunMismatchError, merge_runs, run_reproduction

DATASET_KINDS = ("ocid", "osd", "hiod", "folder", "bundled")


def _load_factory(spec: str):
    """``module:function`` -> the function (it receives the PipelineConfig, returns Backends)."""
    module, _, name = spec.partition(":")
    if not module or not name:
        raise ValueError(f"--backends-factory: expected MODULE:FUNCTION, got {spec!r}")
    return getattr(importlib.import_module(module), name)


def _parse_set(items) -> dict:
    overrides = {}
    fields = {f.name for f in dataclasses.fields(PipelineConfig)}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or key not in fields:
            raise ValueError(f"--set: expected KEY=VALUE with KEY a PipelineConfig field ({sorted(fields)}), "
                             f"got {item!r}")
        try:
            overrides[key] = json.loads(value)
        except json.JSONDecodeError:
            overrides[key] = value
    return overrides


def reproduce_parser() -> argparse.ArgumentParser:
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
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    from .launcher import add_launcher_arguments

    add_launcher_arguments(p)  # --launcher {local,slurm} and the SLURM job array's options
    return p


def config_from_args(args) -> PipelineConfig:
    settings = _parse_set(args.set)
    settings["backend"] = args.backend
    if args.tau is not None:
        settings["tau"] = args.tau
    if args.no_entropy_weighting:
        settings["entropy_weighting"] = False
    if args.prompt is not None:
        settings["prompt_type"] = args.prompt
    if args.seed is not None:
        settings["seed"] = args.seed
    return PipelineConfig(**settings)


def _fail(exc: Exception) -> int:
    print(f"error: {exc}", file=sys.stderr)
    return 2


def reproduce_main(argv=None) -> int:
    args = reproduce_parser().parse_args(argv)
    try:
        config = config_from_args(args)
        from .launcher import is_launch_folder, launch_main

        if args.launcher == "slurm" or is_launch_folder(args.out):
            return launch_main(args, config)  # the shards as a SLURM job array (launcher.py)
        factory = _load_factory(args.backends_factory) if args.backends_factory else None
        summary = run_reproduction(args.dataset, args.root, args.method, args.out, config=config,
                                   limit=args.limit, shard=args.shard, backends_factory=factory,
                                   progress=not args.no_progress, plots=not args.no_plots, verbose=True,
                                   taus=args.tau_sweep, on_error=args.on_error)
    except (RunMismatchError, ValueError, TypeError, FileNotFoundError, RuntimeError) as exc:
        return _fail(exc)
    failed = f", {summary['n_failed']} of them failed" if summary.get("n_failed") else ""
    print(f"{summary['n_recorded']} of {summary['n_expected']} frames recorded{failed} in {args.out} "
          f"(summary.json, summary.csv/.md/.tex)")
    return 0 if summary["complete"] else 1


def merge_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m zisvfm_lite merge",
                                description="Combine the shards of one reproduction run and check that every "
                                            "frame is there exactly once.")
    p.add_argument("runs", nargs="+", help="the shard folders, or one cluster launch folder (--launcher slurm)")
    p.add_argument("--out", default=None, help="folder for the merged summary, tables and plots")
    p.add_argument("--tau-sweep", nargs="?", const="default", default=None, metavar="START:STOP:STEP")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    return p


def merge_main(argv=None) -> int:
    args = merge_parser().parse_args(argv)
    try:
        from .launcher import expand_launch_folders

        runs, out = expand_launch_folders(args.runs, args.out)  # a launch folder: its shards, merged into it
        summary = merge_runs(runs, out=out, plots=not args.no_plots, taus=args.tau_sweep,
                             progress=not args.no_progress)
    except (RunMismatchError, ValueError, FileNotFoundError) as exc:
        return _fail(exc)
    print(f"merged {len(summary['run_dirs'])} shard(s): {summary['n_recorded']} frames, none missing or twice"
          + (f"; written to {out}" if out else ""))
    return 0


def table_main(argv=None) -> int:
    """``python -m zisvfm_lite.reproduce table RUN... --out PREFIX``: one table row per finished run."""
    from .tables import format_console, table_for_runs

    p = argparse.ArgumentParser(prog="python -m zisvfm_lite.reproduce table")
    p.add_argument("runs", nargs="+", help="run or merged folders (each with summary.json)")
    p.add_argument("--out", default=None, help="prefix of the .csv/.md/.tex files")
    args = p.parse_args(argv)
    try:
        rows = table_for_runs(args.runs, args.out)
    except (ValueError, FileNotFoundError) as exc:
        return _fail(exc)
    print(format_console(rows))
    return 0


def sweep_main(argv=None) -> int:
    """``python -m zisvfm_lite.reproduce sweep RUN... [--taus START:STOP:STEP] --out DIR``."""
    from .sweep import save_tau_sweep, tau_sweep

    p = argparse.ArgumentParser(prog="python -m zisvfm_lite.reproduce sweep")
    p.add_argument("runs", nargs="+", help="the folder(s) of one zisvfm- run (all shards)")
    p.add_argument("--taus", default="default")
    p.add_argument("--out", required=True)
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    try:
        sweep = tau_sweep(args.runs, args.taus, progress=not args.no_progress)
    except (RunMismatchError, ValueError, FileNotFoundError) as exc:
        return _fail(exc)
    paths = save_tau_sweep(sweep, args.out)
    best = max(range(len(sweep["taus"])), key=lambda i: sweep["metrics"]["overlap_f"][i])
    print(f"tau sweep over {sweep['n_frames']} frames: best overlap F {100 * sweep['metrics']['overlap_f'][best]:.1f} "
          f"at tau = {sweep['taus'][best]:g}; written {', '.join(str(p) for p in paths.values())}")
    print(f"note: {sweep['note']}")
    return 0


SUBCOMMANDS = {"run": reproduce_main, "merge": merge_main, "table": table_main, "sweep": sweep_main}


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in SUBCOMMANDS:
        print("usage: python -m zisvfm_lite.reproduce {run,merge,table,sweep} ...")
        return 2
    return SUBCOMMANDS[argv[0]](argv[1:])
