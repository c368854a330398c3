"""Command line: ``python -m zisvfm_lite COMMAND`` (``./kit run`` and ``./kit site`` call it too).

  run-notebooks   execute the notebook sequence with papermill into runs/ (the kit's main job)
  site            build the lessons as static HTML pages with an index (./kit site)
  scenes          list the scenes the kit can see; --check ROOT a dataset root; --regenerate,
                  --check-bundled or --recipe NAME the seeded synthetic scenes
  fetch-models    download the official SAM / DINOv2 checkpoints into the cache
  reproduce       run a method over a dataset, resumable and sharded (the paper's tables)
  merge           combine the shards of a reproduction into one summary
  table           print several runs side by side in the paper's layout
  sweep           recompute the tau sweep (Fig. 9) of a ZISVFM- run from its stored scores
  export-grasp-input  a frame's masks, depth (m), RGB and K as Contact-GraspNet's --np_path .npy

``python -m zisvfm_lite COMMAND --help`` explains each one.
"""
from __future__ import annotations

import sys

from .validation import MissingExtraError
from .models.fetch import fetch_main
from .notebook_runner import main as run_notebooks_main
from .notebook_runner import site_main
from .reproduce.cli import merge_main, reproduce_main, sweep_main, table_main
from .robot.cli import export_main
from .scenes.cli import scenes_main

COMMANDS = {"run-notebooks": run_notebooks_main, "site": site_main, "scenes": scenes_main,
            "fetch-models": fetch_main, "reproduce": reproduce_main, "merge": merge_main, "table": table_main,
            "sweep": sweep_main, "export-grasp-input": export_main}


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
    if not argv or argv[0] not in COMMANDS:
        print(__doc__.strip())
        return 0 if argv and argv[0] in ("-h", "--help") else 2
    try:
        return int(COMMANDS[argv[0]](argv[1:]) or 0)
    except MissingExtraError as missing:
        print(f"error: {missing}", file=sys.stderr)
        return 2
