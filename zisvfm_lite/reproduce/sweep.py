"""The tau ablation of Fig. 9: ZISVFM-'s prediction at any tau, from stage-2 scores, without rerunning a model.

For ZISVFM- (no point prompts; the variant Fig. 9 uses) the prediction of a frame is exactly
the independent proposals of Algorithm 1 whose background score does not exceed tau (the end
of Sec. III-D). A run stores both per frame (the proposals as a label map, the scores in the
JSONL record), so :func:`tau_sweep` rebuilds the prediction at every tau of :data:`TAUS` with
:func:`prediction_at`; lesson 05 sweeps its scenes in memory with the same
:func:`sweep_means`, and both pick the best tau with :func:`best_tau`. Fig. 9 has no published
numbers (:func:`.published.figure_9_note`).
"""
from __future__ import annotations

import io
import warnings
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..algorithms.background import remove_background_masks
from ..algorithms.label_maps import masks_to_labels
from ..evaluation import METRIC_KEYS, evaluate_frame, summarize
from ..viz.ablations import show_tau_sweep
from .published import METRIC_HEADERS, figure_9_note
from .records import atomic_write_bytes, atomic_write_json, label_map_to_proposals, read_label_png
from .run_checks import expected_indices, load_runs, reopen_dataset

with warnings.catch_warnings():  # tqdm.auto warns "IProgress not found" in a kernel without ipywidgets
    warnings.simplefilter("ignore")
    from tqdm.auto import tqdm

def save_png(figure, path) -> Path:
    """Write ``figure`` as a PNG, atomically, and close it (a pyplot figure is then not shown in a notebook).

    Parameters
    ----------
    figure : matplotlib.figure.Figure
        The figure.
    path : str or pathlib.Path
        The PNG to write.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    plt.close(figure)
    return atomic_write_bytes(path, buffer.getvalue())


#: The one tau grid of the kit (lessons 05 and 06, ``--tau-sweep``): 0.00, 0.01, ..., 1.00, the range
#: Fig. 9's text discusses (tau < 0.15 up to tau > 0.75); it holds the paper's 0.47.
TAUS = tuple(round(0.01 * i, 2) for i in range(101))


class TauSweepResult(dict):
    """Fig. 9: the data-set means of every metric at each tau, a ``{tau: summary}`` dict in tau order.

    Parameters
    ----------
    taus : sequence of float
        The thresholds.
    summaries : sequence of dict
        The means of every metric, one per tau.
    """

    def __init__(self, taus, summaries):
        if len(taus) != len(summaries):
            raise ValueError(f"summaries: expected one per tau ({len(taus)}), got {len(summaries)}")
        super().__init__(zip(taus, summaries))

    @classmethod
    def from_stored(cls, data: dict) -> "TauSweepResult":
        """The sweep :func:`tau_sweep` returns (or ``tau_sweep.json`` holds).

        Parameters
        ----------
        data : dict
            With ``"taus"`` (list of float) and ``"metrics"`` ({metric: [mean per tau]}).

        Returns
        -------
        TauSweepResult
            The same numbers, one summary per tau.
        """
        taus = tuple(float(t) for t in data["taus"])
        return cls(taus, tuple({k: float(data["metrics"][k][i]) for k in METRIC_KEYS} for i in range(len(taus))))


def best_tau(sweep, key: str = "overlap_f") -> float:
    """The kit's one rule for the best tau: the largest ``key``; on a tie, the smallest tau.

    Parameters
    ----------
    sweep : mapping
        ``{tau: summary}`` (a :class:`TauSweepResult` or a dict).
    key : str, default "overlap_f"
        The metric.

    Returns
    -------
    float
        The best tau.
    """
    taus = sorted(sweep)
    return taus[int(np.argmax([sweep[t][key] for t in taus]))]


def parse_taus(spec) -> list[float]:
    """The taus of a sweep.

    Parameters
    ----------
    spec : str or sequence of float or None
        ``"START:STOP:STEP"`` (inclusive of STOP), ``"a,b,c"``, a sequence of numbers, or
        None / ``"default"`` for :data:`TAUS`.

    Returns
    -------
    list of float
        The thresholds.
    """
    if spec is None or spec == "default":
        return list(TAUS)
    if isinstance(spec, str):
        try:
            if ":" in spec:
                start, stop, step = (float(p) for p in spec.split(":"))
                if step <= 0 or stop < start:
                    raise ValueError
                count = int(np.floor((stop - start) / step + 1e-9)) + 1
                return [round(start + i * step, 10) for i in range(count)]
            return [float(p) for p in spec.split(",") if p.strip()]
        except ValueError:
            raise ValueError(f"taus: expected 'START:STOP:STEP' (STEP > 0) or 'a,b,c', got {spec!r}") from None
    taus = [float(t) for t in spec]
    if not taus or not all(np.isfinite(taus)):
        raise ValueError(f"taus: expected finite thresholds, got {spec!r}")
    return taus


def prediction_at(proposals: np.ndarray, scores, tau: float) -> np.ndarray:
    """ZISVFM-'s label map at ``tau``: stage 2's decision on the independent proposals (end of Sec. III-D).

    Parameters
    ----------
    proposals : ndarray (M, H, W) bool
        The independent proposals.
    scores : array-like (M,)
        Their background scores (NaN: removed).
    tau : float
        The threshold.

    Returns
    -------
    ndarray (H, W) int32
        The label map of the proposals kept.
    """
    kept, _ = remove_background_masks(proposals, scores, tau)
    return masks_to_labels(kept)


def sweep_means(frames, taus, progress: bool = False) -> TauSweepResult:
    """The means over frames of every metric of :func:`prediction_at` at each tau.

    Distinct keep-sets are evaluated once per frame (a frame with M masks has at most M + 1).

    Parameters
    ----------
    frames : iterable of (proposals, scores, labels)
        Per frame: the independent proposals, their scores and the ground-truth label map.
    taus : sequence of float
        The thresholds.
    progress : bool, default False
        A progress bar.

    Returns
    -------
    TauSweepResult
        ``{tau: summary}`` (:func:`~zisvfm_lite.evaluation.summarize` of the frames).
    """
    taus = tuple(float(t) for t in taus)
    per_tau = [[] for _ in taus]
    for proposals, scores, gt in tqdm(frames, desc="tau sweep", unit="frame", disable=not progress):
        scores = np.array([np.nan if s is None else s for s in scores], np.float64)
        cache: dict[bytes, dict] = {}
        for i, tau in enumerate(taus):
            key = np.packbits(np.nan_to_num(scores, nan=np.inf) <= tau).tobytes() + len(scores).to_bytes(4, "little")
            if key not in cache:
                cache[key] = evaluate_frame(prediction_at(proposals, scores, tau), gt)
            per_tau[i].append(cache[key])
    if not per_tau or not per_tau[0]:
        raise ValueError("frames: no evaluated frame to sweep")
    return TauSweepResult(taus, tuple(summarize(frames_at) for frames_at in per_tau))


def _stored_frames(records, reader):
    """(proposals, scores, labels) of each stored frame, checking that the dataset has not changed."""
    for record in records:
        frame_id = str(reader.frame_id(record["index"]))
        if frame_id != record["frame_id"]:
            raise ValueError(f"reader: frame {record['index']} is {frame_id!r} now but {record['frame_id']!r} "
                             "in the run; the dataset changed")
        labels = read_label_png(Path(record["run_dir"]) / record["proposals"])
        yield label_map_to_proposals(labels, len(record["scores"])), record["scores"], reader[record["index"]].labels


def tau_sweep(run_dirs, taus=None, reader=None, progress: bool = True) -> dict:
    """Fig. 9: dataset means of every metric at each tau, from the stored scores of ZISVFM- run(s).

    Parameters
    ----------
    run_dirs : path or list of path
        One run folder, or all shards of one run (checked as :func:`.run_checks.load_runs` does).
    taus : str or sequence of float or None
        As for :func:`parse_taus`.
    reader : DatasetReader or None
        The dataset, for the ground truth (reopened from run.json when omitted).
    progress : bool
        A progress bar.

    Returns
    -------
    dict
        ``{"taus", "metrics": {metric: [mean per tau]}, "n_frames", "method", "dataset",
        "config_hash", "run_tau", "is_standin", "run_dirs", "note"}`` (saved as tau_sweep.json;
        :meth:`TauSweepResult.from_stored` reads it).
    """
    run_dirs = [run_dirs] if isinstance(run_dirs, (str, Path)) else run_dirs
    taus = parse_taus(taus)
    info, records, _ = load_runs(run_dirs)
    method = info["identity"]["method"]
    if method != "zisvfm-":
        raise ValueError(f"method: the tau sweep recomputes stage 2's decision only, which is the final output "
                         f"of 'zisvfm-' alone (Fig. 9 uses ZISVFM-); this run is {method!r}")
    reader = reader if reader is not None else reopen_dataset(info)
    if reader is None:
        raise FileNotFoundError("the tau sweep needs the ground truth: pass reader= or make the dataset "
                                "reachable at the root recorded in run.json")
    expected = set(expected_indices(info))
    chosen = sorted((r for r in records if r["index"] in expected and r.get("metrics") is not None),
                    key=lambda r: r["index"])
    sweep = sweep_means(_stored_frames(chosen, reader), taus, progress)
    return {"taus": list(taus), "metrics": {k: [sweep[t][k] for t in sweep] for k in METRIC_KEYS},
            "n_frames": len(chosen), "method": method, "dataset": info["identity"]["dataset"],
            "config_hash": info["identity"]["config_hash"], "run_tau": info["identity"]["config"]["tau"],
            "is_standin": bool(info.get("is_standin")), "run_dirs": [str(d) for d in run_dirs],
            "note": figure_9_note()}


def save_tau_sweep(sweep: dict, out) -> dict[str, Path]:
    """Write ``tau_sweep.json``, ``tau_sweep.csv`` (tau and the seven metrics in percent) and ``tau_sweep.png``.

    Parameters
    ----------
    sweep : dict
        As :func:`tau_sweep` returns.
    out : path
        The folder.

    Returns
    -------
    dict
        ``{"json", "csv", "png": Path}``.
    """
    out = Path(out)
    paths = {"json": atomic_write_json(out / "tau_sweep.json", sweep)}
    lines = ["tau," + ",".join(METRIC_HEADERS[k] for k in METRIC_KEYS)] + [
        f"{tau:g}," + ",".join(f"{100 * sweep['metrics'][k][i]:.1f}" for k in METRIC_KEYS)
        for i, tau in enumerate(sweep["taus"])]
    paths["csv"] = atomic_write_bytes(out / "tau_sweep.csv", ("\n".join(lines) + "\n").encode())
    figure = show_tau_sweep(TauSweepResult.from_stored(sweep), tau=sweep["run_tau"], source=sweep["is_standin"],
                            title=f"tau sweep, ZISVFM- on {sweep['dataset']} ({sweep['n_frames']} frames)")
    paths["png"] = save_png(figure, out / "tau_sweep.png")
    return paths
