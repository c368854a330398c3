"""The tau ablation of Fig. 9, recomputed from stored stage-2 scores, without rerunning any model.

For ZISVFM- (no point prompts; the variant Fig. 9 uses) the prediction of a frame is exactly
the independent proposals of Algorithm 1 whose background score does not exceed tau (the end
of Sec. III-D). A run stores both per frame (the proposals as a label map, the scores in the
JSONL record), so the prediction at any tau is rebuilt with the pipeline's own
:func:`~zisvfm_lite.algorithms.background.remove_background_masks` and evaluated against the
ground truth. Fig. 9 has no published numbers (:func:`.published.figure_9_note`).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..algorithms.background import remove_background_masks
from ..algorithms.label_maps import masks_to_labels
from ..evaluation.metrics import METRIC_KEYS, evaluate_frame
from .published import figure_9_note
from .records import atomic_write_bytes, atomic_write_json, label_map_to_proposals, read_label_png
from .shards import expected_indices, load_runs, reopen_dataset

#: 0.00, 0.01, ..., 1.00: the range Fig. 9's text discusses (tau < 0.15 up to tau > 0.75).
DEFAULT_TAUS = tuple(round(0.01 * i, 2) for i in range(101))


def parse_taus(spec) -> list[float]:
    """The taus of a sweep.

    Parameters
    ----------
    spec : str or sequence of float or None
        ``"START:STOP:STEP"`` (inclusive of STOP), ``"a,b,c"``, a sequence of numbers, or
        None / ``"default"`` for :data:`DEFAULT_TAUS`.

    Returns
    -------
    list of float
        The thresholds.
    """
    if spec is None or spec == "default":
        return list(DEFAULT_TAUS)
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


def frame_prediction_at(proposals: np.ndarray, scores, tau: float) -> np.ndarray:
    """ZISVFM-'s label map at ``tau``: stage 2's decision on the stored independent proposals.

    Parameters
    ----------
    proposals : ndarray (M, H, W) bool
        The independent proposals.
    scores : array-like (M,)
        Their background scores (NaN: removed).
    tau : float
        The threshold (end of Sec. III-D).

    Returns
    -------
    ndarray (H, W) int32
        The label map of the proposals kept.
    """
    kept, _ = remove_background_masks(proposals, scores, tau)
    return masks_to_labels(kept)


def tau_sweep(run_dirs, taus=None, reader=None, progress: bool = True) -> dict:
    """Fig. 9: dataset means of every metric at each tau, from the stored scores of ZISVFM- run(s).

    The kit's one ``tau_sweep``; its in-memory twin over a few scenes is
    :func:`zisvfm_lite.reproduce.experiments.scene_tau_sweep`, and both are drawn as a
    :class:`~zisvfm_lite.reproduce.experiments.TauSweepResult` (``TauSweepResult.from_stored``
    reads this function's result). Distinct keep-sets are evaluated once per frame (a frame
    with M masks has at most M + 1).

    Parameters
    ----------
    run_dirs : path or list of path
        One run folder, or all shards of one run (checked as :func:`.shards.load_runs` does).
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
        "config_hash", "run_tau", "is_standin", "run_dirs", "note"}`` (saved as tau_sweep.json).
    """
    from tqdm.auto import tqdm

    if isinstance(run_dirs, (str, Path)):
        run_dirs = [run_dirs]
    taus = parse_taus(taus)
    info, records, _ = load_runs(run_dirs)
    method = info["identity"]["method"]
    if method != "zisvfm-":
        raise ValueError(f"method: the tau sweep recomputes stage 2's decision only, which is the final output "
                         f"of 'zisvfm-' alone (Fig. 9 uses ZISVFM-); this run is {method!r}")
    if reader is None:
        reader = reopen_dataset(info)
        if reader is None:
            raise FileNotFoundError("the tau sweep needs the ground truth: pass reader= or make the dataset "
                                    "reachable at the root recorded in run.json")
    expected = set(expected_indices(info))
    chosen = sorted((r for r in records if r["index"] in expected and r.get("metrics") is not None),
                    key=lambda r: r["index"])
    if not chosen:
        raise ValueError("records: no evaluated frame to sweep")
    table = np.zeros((len(taus), len(chosen), len(METRIC_KEYS)))
    for j, record in enumerate(tqdm(chosen, desc="tau sweep", unit="frame", disable=not progress)):
        frame_id = str(reader.frame_id(record["index"])) if hasattr(reader, "frame_id") else str(record["index"])
        if frame_id != record["frame_id"]:
            raise ValueError(f"reader: frame {record['index']} is {frame_id!r} now but {record['frame_id']!r} "
                             "in the run; the dataset changed")
        gt = reader[record["index"]].labels
        scores = np.array([np.nan if s is None else s for s in record["scores"]], np.float64)
        proposals = label_map_to_proposals(read_label_png(Path(record["run_dir"]) / record["proposals"]),
                                           len(scores))
        cache: dict[bytes, list[float]] = {}
        for i, tau in enumerate(taus):
            keep = np.nan_to_num(scores, nan=np.inf) <= tau
            key = np.packbits(keep).tobytes() + len(keep).to_bytes(4, "little")
            if key not in cache:
                result = evaluate_frame(frame_prediction_at(proposals, scores, tau), gt)
                cache[key] = [result[k] for k in METRIC_KEYS]
            table[i, j] = cache[key]
    means = table.mean(axis=1)
    return {"taus": list(taus), "metrics": {k: means[:, m].tolist() for m, k in enumerate(METRIC_KEYS)},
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
    from .plots import plot_tau_sweep
    from .tables import METRIC_HEADERS, STANDIN_NOTE

    out = Path(out)
    paths = {"json": atomic_write_json(out / "tau_sweep.json", sweep)}
    lines = ["tau," + ",".join(METRIC_HEADERS[k] for k in METRIC_KEYS)]
    for i, tau in enumerate(sweep["taus"]):
        lines.append(f"{tau:g}," + ",".join(f"{100 * sweep['metrics'][k][i]:.1f}" for k in METRIC_KEYS))
    paths["csv"] = atomic_write_bytes(out / "tau_sweep.csv", ("\n".join(lines) + "\n").encode())
    title = f"tau sweep, ZISVFM- on {sweep['dataset']} ({sweep['n_frames']} frames)"
    if sweep["is_standin"]:
        title += f"\n({STANDIN_NOTE})"
    paths["png"] = plot_tau_sweep(sweep, out / "tau_sweep.png", title=title)
    return paths
