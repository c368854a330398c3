"""Command line: ``python -m zisvfm_lite COMMAND``.

  run-notebooks   execute the notebook sequence with papermill into runs/ (the kit's main job)
  site            build the lessons as static HTML pages with an index (./kit site)
  scenes          list the bundled scenes and any shared or user folder with object counts
  fetch-models    download the official SAM / DINOv2 checkpoints into the cache
  reproduce       run a method over a dataset, resumable and sharded (the paper's tables)
  merge           combine the shards of a reproduction into one summary
  table           print several runs side by side in the paper's layout
  sweep           recompute the tau sweep (Fig. 9) of a ZISVFM- run from its stored scores
  bench           print the benchmark figures (Algorithm 1, evaluation, stand-ins, models)
  export-grasp-input  a frame's masks, depth (m), RGB and K as Contact-GraspNet's --np_path .npy
"""
from __future__ import annotations

import argparse
import sys

from ._lazy import MissingExtraError


def _run_notebooks(argv):
    from .notebook_runner import main as run

    return run(argv)


def _site(argv):
    from .notebook_runner import site_main

    return site_main(argv)


def _scenes(argv):
    from .scenes import list_scenes_report

    parser = argparse.ArgumentParser(prog="python -m zisvfm_lite scenes")
    parser.add_argument("folders", nargs="*", help="extra folders of *_rgb.png / *_depth.png / *_label.png")
    parser.add_argument("--check", metavar="ROOT", default=None,
                        help="compare a dataset root with its reader's layout and the paper's frame counts "
                             "(OCID 2,390, OSD 111, HIOD 74); exit 1 when frames are missing")
    parser.add_argument("--dataset", choices=("ocid", "osd", "hiod", "folder"), default=None,
                        help="with --check: the dataset's reader (default: the first whose layout fits)")
    args = parser.parse_args(argv)
    if args.check is None:
        if args.dataset is not None:
            parser.error("--dataset: only with --check ROOT")
        print(list_scenes_report(args.folders))
        return 0
    from .scenes.cli import check_dataset_root

    ok, report = check_dataset_root(args.check, args.dataset)
    print(report if ok else f"error: {report}", file=sys.stdout if ok else sys.stderr)
    return 0 if ok else 1


def _fetch_models(argv):
    from .models.fetch import fetch_main

    return fetch_main(argv)


def _reproduce(argv):
    from .reproduce.cli import reproduce_main

    return reproduce_main(argv)


def _merge(argv):
    from .reproduce.cli import merge_main

    return merge_main(argv)


def _table(argv):
    from .reproduce.cli import table_main

    return table_main(argv)


def _sweep(argv):
    from .reproduce.cli import sweep_main

    return sweep_main(argv)


def _export_grasp_input(argv):
    from .robot.cli import export_main

    return export_main(argv)


def _bench(argv):
    from .bench import main as bench

    return bench(argv)


COMMANDS = {"run-notebooks": _run_notebooks, "site": _site, "scenes": _scenes, "fetch-models": _fetch_models,
            "reproduce": _reproduce, "merge": _merge, "table": _table, "sweep": _sweep, "bench": _bench,
            "export-grasp-input": _export_grasp_input}


def main(argv=None) -> int:
    """Run ``python -m zisvfm_lite COMMAND [ARGS]``: dispatch to the command's own entry point.

    Without a command, with ``-h`` / ``--help`` or with an unknown command, prints the module's
    list of commands instead.

    Parameters
    ----------
    argv : list of str, optional
        The command and its arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The command's exit status; 0 for ``--help``, 2 for a missing or unknown command or a
        missing optional extra (the message names it and the pip line that adds it).
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in COMMANDS:
        print(__doc__.strip())
        return 0 if argv and argv[0] in ("-h", "--help") else 2
    try:
        return int(COMMANDS[argv[0]](argv[1:]) or 0)
    except MissingExtraError as missing:
        print(f"error: {missing}", file=sys.stderr)
        return 2
