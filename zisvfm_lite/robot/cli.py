"""Contact-GraspNet's input file (Sec. IV-G: the masks go to Contact-GraspNet for grasp poses) and
``python -m zisvfm_lite export-grasp-input``, which writes a frame's masks as that file.

Contact-GraspNet (Sundermeyer et al., ICRA 2021; github.com/NVlabs/contact_graspnet) reads
``inference.py --np_path FILE.npy`` with ``np.load(FILE, allow_pickle=True).item()``: a dict
with

* ``depth``  (H, W) float, **metres**, 0 = no measurement;
* ``K``      (3, 3) camera matrix;
* ``segmap`` (H, W) int, 0 = background, 1..K = objects (``--local_regions`` /
  ``--filter_grasps`` crop and filter per object);
* ``rgb``    (H, W, 3) uint8, optional, used for display only. Its loader converts it with
  ``cv2.cvtColor(rgb, cv2.COLOR_BGR2RGB)``, i.e. it expects OpenCV's **BGR** channel order,
  so that is what is written by default (``rgb_order="rgb"`` writes the kit's RGB order for
  other readers).

Nothing else goes into the ``.npy`` (other readers unpack it too); where the masks came from
(stand-in or foundation models, which intrinsics) goes into a JSON file beside it.

The command takes the frame and its masks from one of three sources:

* ``--scene NAME``: a bundled scene (or a shared sample), segmented now with ``--backend``;
* ``--rgb F --depth F``: your own frame (depth in millimetres, or ``--depth-scale``);
* ``--run DIR --frame ID``: the stored prediction of a reproduction run (a run folder, a
  merged folder, or a cluster launch folder after ``merge``), on the frame it was made on.

``--ground-truth`` uses the scene's labels instead of masks (to try a grasp planner with
perfect masks). Intrinsics come from the scene, or from ``--K``; missing or default
intrinsics are refused unless ``--assume-default-intrinsics``.
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..camera import DEFAULTS_TEXT, MM_PER_M, parse_intrinsics, require_intrinsics
from ..config import BACKENDS, PipelineConfig
from ..pipeline import ZISVFM
from ..reproduce.records import FRAMES_FILE, RUN_FILE, FrameLog, read_json, read_label_png
from ..reproduce.run_checks import read_run_json
from ..scenes.datasets import load_scenes, open_dataset, pick_scene
from ..scenes.scene import load_scene, relabel_consecutive
from ..validation import as_label_map, as_metric_depth, as_rgb_image, check_choice
from ..viz.common import format_table
from .pointcloud import clouds_table, object_clouds, write_ply

GRASPNET_KEYS = ("rgb", "depth", "K", "segmap")
RGB_ORDERS = ("bgr", "rgb")


def contact_graspnet_input(rgb, depth_mm, intrinsics, labels, rgb_order: str = "bgr",
                           allow_default_intrinsics: bool = False) -> dict:
    """The dict Contact-GraspNet's ``inference.py --np_path`` loads.

    Parameters
    ----------
    rgb : array-like, shape (H, W, 3) uint8
        The colour image in the kit's RGB order.
    depth_mm : array-like, shape (H, W)
        Depth in millimetres, 0 = hole (written as metres); depth already in metres is refused
        (:func:`~zisvfm_lite.validation.as_metric_depth`).
    intrinsics : Intrinsics
        The frame's camera; refused when missing or marked ``defaulted`` unless
        ``allow_default_intrinsics``.
    labels : array-like, shape (H, W)
        Instance labels (0 = not an object); renumbered to 1..K.
    rgb_order : {"bgr", "rgb"}
        Channel order written under ``rgb`` ("bgr": what Contact-GraspNet's loader expects).
    allow_default_intrinsics : bool
        Accept the kit's default intrinsics.

    Returns
    -------
    dict
        ``rgb`` (H, W, 3) uint8, ``depth`` (H, W) float32 metres, ``K`` (3, 3) float64,
        ``segmap`` (H, W) int32.
    """
    check_choice(rgb_order, "rgb_order", RGB_ORDERS)
    rgb = as_rgb_image(rgb, "rgb")
    require_intrinsics(intrinsics, allow_default_intrinsics, rgb.shape)  # the principal point in the image
    depth = (as_metric_depth(depth_mm, "depth_mm", np.float64) / MM_PER_M).astype(np.float32)
    if depth.shape != rgb.shape[:2]:
        raise ValueError(f"depth_mm: expected the RGB image's size {rgb.shape[:2]}, got {depth.shape}")
    segmap = relabel_consecutive(as_label_map(labels, "labels", rgb.shape[:2]))
    colour = np.ascontiguousarray(rgb[..., ::-1] if rgb_order == "bgr" else rgb)
    return {"rgb": colour, "depth": depth, "K": np.asarray(intrinsics.matrix, np.float64), "segmap": segmap}


def save_contact_graspnet_input(path, data: dict, provenance: dict | None = None) -> Path:
    """Write the dict as a pickled 0-d ``.npy`` (``np.save``), and ``provenance`` as JSON beside it.

    Parameters
    ----------
    path : str or Path
        Must end in ``.npy`` (``np.save`` would append it otherwise, and Contact-GraspNet picks
        its loader by the extension).
    data : dict
        From :func:`contact_graspnet_input`.
    provenance : dict, optional
        Written to ``<path without .npy>.json`` (scene, masks' source, intrinsics, units).

    Returns
    -------
    Path
        The ``.npy`` written.
    """
    path = Path(path)
    if path.suffix != ".npy":
        raise ValueError(f"path: expected a file name ending in .npy (Contact-GraspNet's --np_path), got {path.name!r}")
    check_graspnet_dict(data)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.save(path, {k: data[k] for k in GRASPNET_KEYS}, allow_pickle=True)
    if provenance is not None:
        path.with_suffix(".json").write_text(json.dumps(provenance, indent=1, sort_keys=True) + "\n")
    return path


def load_contact_graspnet_input(path) -> dict:
    """Read a file as Contact-GraspNet does (``np.load(path, allow_pickle=True).item()``), checked.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    dict
        ``rgb``, ``depth``, ``K``, ``segmap`` as stored.
    """
    data = np.load(Path(path), allow_pickle=True)
    if data.shape != ():
        raise ValueError(f"{path}: expected a pickled dict (a 0-d object array), got an array of shape {data.shape}")
    return check_graspnet_dict(data.item())


def check_graspnet_dict(data) -> dict:
    """ValueError unless ``data`` has Contact-GraspNet's keys with consistent shapes and dtypes.

    Parameters
    ----------
    data : dict
        The dict to check: ``rgb`` (H, W, 3) uint8, ``depth`` (H, W) float metres,
        ``segmap`` (H, W) integers and ``K`` 3x3.

    Returns
    -------
    dict
        ``data`` itself.

    Raises
    ------
    TypeError
        If ``data`` is not a dict.
    ValueError
        If a key is missing or a shape or dtype is wrong; the message lists every problem.
    """
    if not isinstance(data, dict):
        raise TypeError(f"data: expected a dict with keys {GRASPNET_KEYS}, got {type(data).__name__}")
    if not set(GRASPNET_KEYS) <= set(data):
        raise ValueError(f"data: expected a dict with keys {GRASPNET_KEYS}, got {sorted(data)}")
    depth, rgb, segmap = (np.asarray(data[k]) for k in ("depth", "rgb", "segmap"))
    expected = {"depth": ("(H, W) float metres", depth.ndim == 2 and depth.dtype.kind == "f"),
                "rgb": (f"{depth.shape + (3,)} uint8", rgb.shape == depth.shape + (3,) and rgb.dtype == np.uint8),
                "segmap": (f"{depth.shape} integers", segmap.shape == depth.shape and segmap.dtype.kind in "iu"),
                "K": ("3x3", np.shape(data["K"]) == (3, 3))}
    problems = [f"{key}: expected {what}, got {np.shape(data[key])} {np.asarray(data[key]).dtype}"
                for key, (what, ok) in expected.items() if not ok]
    if problems:
        raise ValueError("; ".join(problems))
    return data


def _stored_frame(run_dir, frame):
    """(scene, stored label map, provenance) of one frame of a reproduction run."""
    run_dir = Path(run_dir)
    info_path = next((run_dir / n for n in (RUN_FILE, "merge.json") if (run_dir / n).is_file()), None)
    if info_path is None:
        raise FileNotFoundError(f"--run {run_dir}: no {RUN_FILE} or merge.json; expected a run folder, or a cluster "
                                "launch folder after `python -m zisvfm_lite merge`")
    info = read_run_json(info_path) if info_path.name == RUN_FILE else read_json(info_path)
    records, _ = FrameLog(run_dir / FRAMES_FILE).load(repair=False)
    record = next((r for r in records if str(frame) in (r["frame_id"], str(r["index"]))), None)
    if frame is None or record is None:
        raise ValueError(f"--frame: {frame!r} is not recorded in {run_dir} (recorded: "
                         f"{[r['frame_id'] for r in records[:5]]}{' ...' if len(records) > 5 else ''})")
    identity = info["identity"]
    reader = open_dataset(identity["dataset"], identity["root"])
    if reader.frame_id(record["index"]) != record["frame_id"]:
        raise ValueError(f"--run: frame {record['index']} of {identity['dataset']} at {identity['root']} is now "
                         f"{reader.frame_id(record['index'])!r}, not {record['frame_id']!r}; the dataset changed")
    labels = read_label_png(Path(record.get("run_dir", run_dir)) / record["prediction"])
    provenance = {k: record.get(k) for k in ("frame_id", "index", "method", "config_hash")}
    provenance.update(run=str(run_dir), masks=f"stored prediction ({info.get('backend')})",
                      is_standin=bool(record.get("is_standin")))
    return reader[record["index"]], labels, provenance


def _load_frame(args) -> tuple:
    """(scene, stored labels or None, provenance) from the command's source arguments."""
    if args.run is not None:
        return _stored_frame(args.run, args.frame)
    if args.rgb is None:
        scene = pick_scene(load_scenes("bundled+shared"), args.scene, argument="--scene")
        return scene, None, {"scene": scene.name, "dataset": scene.source.dataset}
    return load_scene(args.rgb, args.depth, depth_scale=args.depth_scale), None, {"rgb": args.rgb, "depth": args.depth}


def _export(args) -> tuple:
    """Write the command's files; (path, clouds, provenance, intrinsics) for the report."""
    misuse = {"--frame: only with --run": args.run is None and args.frame is not None,
              "--depth: only with --rgb (your own frame)": args.rgb is None and args.depth is not None,
              "--ground-truth: your own frame has no labels here; use --scene or --run": args.rgb and args.ground_truth,
              "--depth: needed with --rgb (depth in millimetres, 0 = hole)": args.rgb and args.depth is None}
    problem = next((message for message, wrong in misuse.items() if wrong), None)
    if problem:
        raise ValueError(problem)
    scene, labels, provenance = _load_frame(args)
    intrinsics = parse_intrinsics(args.K) if args.K else scene.intrinsics
    require_intrinsics(intrinsics, args.assume_default_intrinsics, scene.rgb.shape)  # before the segmentation
    if labels is None and args.ground_truth:
        if scene.labels is None:
            raise ValueError(f"--ground-truth: scene {scene.name!r} has no labels")
        labels = scene.labels
        provenance.update(masks="ground-truth labels", is_standin=False)
    elif labels is None:
        model = ZISVFM(PipelineConfig(backend=args.backend))
        labels = model.segment(scene.rgb, scene.depth).labels
        provenance.update(masks=f"predicted by ZISVFM: {model.backends.label()}", is_standin=bool(model.is_standin))
    data = contact_graspnet_input(scene.rgb, scene.depth, intrinsics, labels, rgb_order=args.rgb_order,
                                  allow_default_intrinsics=args.assume_default_intrinsics)
    provenance.update(intrinsics=dict(asdict(intrinsics), **{"from": "--K" if args.K else "the scene"}),
                      depth_unit="m", rgb_channel_order=args.rgb_order, n_objects=int(data["segmap"].max()),
                      reader="Contact-GraspNet inference.py --np_path (np.load(..., allow_pickle=True).item())")
    path = save_contact_graspnet_input(args.out, data, provenance)
    clouds = object_clouds(data["segmap"], scene.depth, intrinsics, rgb=scene.rgb,
                           allow_default_intrinsics=args.assume_default_intrinsics)
    if args.ply:
        write_ply(args.ply, clouds, comment=provenance["masks"].splitlines()[0])
    return path, clouds, provenance, intrinsics


def export_main(argv=None) -> int:
    """Entry point of ``export-grasp-input`` (its options: see the module docstring and ``--help``).

    Parameters
    ----------
    argv : list of str, optional
        The command-line arguments; None reads ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status: 0 on success, 2 on bad input (the error is printed to stderr).
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--K" in argv[:-1]:  # --K -570,...: argparse would take the value for an option
        i = argv.index("--K")
        argv[i: i + 2] = [f"--K={argv[i + 1]}"]
    p = argparse.ArgumentParser(prog="python -m zisvfm_lite export-grasp-input",
                                description="Write a frame's object masks, depth (metres), RGB and camera matrix as "
                                            "the .npy file Contact-GraspNet's inference.py --np_path reads.")
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--scene", help="a bundled scene (see `python -m zisvfm_lite scenes`) or a shared sample")
    source.add_argument("--rgb", help="your frame's colour image (with --depth)")
    source.add_argument("--run", help="a reproduction run folder (run.json), merged or cluster folder (with --frame)")
    p.add_argument("--depth", help="depth image in millimetres, 0 = hole (16-bit PNG, float TIFF or .npy)")
    p.add_argument("--depth-scale", type=float, default=1.0, help="millimetres per depth unit (default 1)")
    p.add_argument("--frame", help="with --run: the frame id or index")
    p.add_argument("--K", help="intrinsics fx,fy,cx,cy, the 9 numbers of K, or a .json / .npy / .txt file")
    p.add_argument("--assume-default-intrinsics", action="store_true",
                   help=f"accept the kit's defaults ({DEFAULTS_TEXT}) when the camera is unknown")
    p.add_argument("--backend", default="auto", choices=BACKENDS, help="models that make the masks (not for --run)")
    p.add_argument("--ground-truth", action="store_true", help="use the scene's labels instead of predicted masks")
    p.add_argument("--rgb-order", default="bgr", choices=RGB_ORDERS,
                   help="channel order under 'rgb' (default bgr: Contact-GraspNet's loader converts BGR to RGB)")
    p.add_argument("--ply", default=None, help="also write the object point clouds to this .ply file")
    p.add_argument("--out", required=True, help="the .npy file to write")
    args = p.parse_args(argv)
    try:
        path, clouds, provenance, intrinsics = _export(args)
    except (ValueError, FileNotFoundError, KeyError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    rows = clouds_table(clouds)
    print(format_table(rows, ["pixels", "points", "x cm", "y cm", "z cm", "extent cm"], index="object", digits=1)
          if rows else "no objects in the masks")
    if provenance["is_standin"]:
        print("note: these masks come from the STAND-IN models (weight-free teaching models, not SAM/DINOv2); "
              "do not send grasps planned on them to a robot")
    if intrinsics.defaulted:
        print("note: the kit's DEFAULT intrinsics were assumed (--assume-default-intrinsics)")
    print(f"wrote {path} ({len(clouds)} objects; depth in metres, K 3x3, segmap 0 = background, rgb as "
          f"{args.rgb_order.upper()}) and {path.with_suffix('.json').name}"
          + (f"; point clouds in {args.ply}" if args.ply else ""))
    print(f"next: python contact_graspnet/inference.py --np_path={path} --local_regions --filter_grasps")
    return 0
