"""The resumable, sharded reproduction runner for the paper's tables and ablations.

``run_reproduction`` runs a method over a dataset (one crash-safe record per frame),
``merge_runs`` combines shards, ``tau_sweep`` recomputes Fig. 9 from stored scores, and
``write_tables`` writes the paper's layout with the published values beside ours. The lessons run
it from a notebook through :mod:`zisvfm_lite.lessons`.

Module layering (no cycles): ``records`` <- ``run_checks`` <- ``published`` <- ``sweep`` <- ``summary``
<- ``runner`` <- ``launcher`` <- ``cli``.
"""
from .summary import merge_runs
from .run_checks import RunMismatchError
from .runner import METHODS, run_reproduction
from .sweep import TAUS, save_tau_sweep, tau_sweep
from .published import write_tables

__all__ = ["run_reproduction", "merge_runs", "tau_sweep", "save_tau_sweep", "TAUS", "METHODS", "RunMismatchError",
           "write_tables"]
