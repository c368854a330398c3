"""The resumable, sharded reproduction runner for the paper's tables and ablations.

``run_reproduction`` runs a method over a dataset (one crash-safe record per frame),
``merge_runs`` combines shards, ``tau_sweep`` recomputes Fig. 9 from stored scores, and
``tables`` writes the paper's layout with the published values beside ours. The lessons run
it from a notebook through :mod:`zisvfm_lite.lessons`.

Module layering (no cycles): ``records`` <- ``run_checks`` <- ``shards`` <- ``sweep`` <- ``runner``
<- ``merge`` <- ``launcher`` <- ``cli``.
"""
from .published import published_match, published_results, published_row
from .merge import merge_runs
from .methods import METHODS
from .run_checks import RunMismatchError
from .runner import run_reproduction
from .sweep import TAUS, TauSweepResult, best_tau, save_tau_sweep, tau_sweep
from .tables import STANDIN_NOTE, TableRow, table_for_runs, to_csv, to_latex, to_markdown, write_tables

__all__ = ["run_reproduction", "merge_runs", "tau_sweep", "save_tau_sweep", "TAUS", "TauSweepResult", "best_tau",
           "METHODS", "RunMismatchError",
           "published_results", "published_row", "published_match", "table_for_runs", "write_tables",
           "to_csv", "to_markdown", "to_latex", "TableRow", "STANDIN_NOTE"]
