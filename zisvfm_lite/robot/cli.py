"""``python -m zisvfm_lite export-grasp-input``: a frame's masks as Contact-GraspNet's input file.

Three sources of a frame and its masks:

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
import sys
from pathlib import Path

from ..camera import DEFAULTS_TEXT, parse_intrinsics, require_intrinsics
from ..config import BACKENDS, PipelineConfig
from ..pipeline import ZISVFM
from ..reproduce.records import FRAMES_FILE, RUN_FILE, FrameLog, read_json, read_label_png
from ..reproduce.run_checks import read_run_json
from ..scenes.datasets import SHARED_SAMPLES_DIR, BundledDataset, FolderDataset, open_dataset
from ..scenes.scene import load_scene
from ..viz import format_table
from .graspnet import RGB_ORDERS, contact_graspnet_input, save_contact_graspnet_input
from .pointcloud import clouds_table, object_clouds, write_ply


def export_parser() -> argparse.ArgumentParser:
    """The argument parser of ``export-grasp-input``.

    Returns
    -------
    argparse.ArgumentParser
        The parser of the command's options (see the module docstring).
    """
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
    return p


def _named_scene(name: str):
    readers = [BundledDataset()]
    if SHARED_SAMPLES_DIR.is_dir() and any(SHARED_SAMPLES_DIR.glob("*_rgb.png")):
        readers.append(FolderDataset(SHARED_SAMPLES_DIR, kind="samples"))
    for reader in readers:
        if name in reader.frame_ids():
            return reader[reader.index_of(name)]
    names = [n for r in readers for n in r.frame_ids()]
    raise ValueError(f"--scene: expected one of {names}, got {name!r}")


def _stored_frame(run_dir, frame):
    """(scene, stored label map, record, run info) of one frame of a reproduction run."""
    run_dir = Path(run_dir)
    info_path = next((run_dir / n for n in (RUN_FILE, "merge.json") if (run_dir / n).is_file()), None)
    if info_path is None:
        raise FileNotFoundError(f"--run {run_dir}: no {RUN_FILE} or merge.json; expected a run folder, or a cluster "
                                "launch folder after `python -m zisvfm_lite merge`")
    info = read_run_json(info_path) if info_path.name == RUN_FILE else read_json(info_path)
    records, _ = FrameLog(run_dir / FRAMES_FILE).load(repair=False)
    if frame is None:
        raise ValueError(f"--frame: which frame? e.g. {[r['frame_id'] for r in records[:5]]}")
    chosen = [r for r in records if r["frame_id"] == str(frame) or str(r["index"]) == str(frame)]
    if not chosen:
        raise ValueError(f"--frame: {frame!r} is not recorded in {run_dir} (recorded: "
                         f"{[r['frame_id'] for r in records[:5]]}{' ...' if len(records) > 5 else ''})")
    record = chosen[0]
    identity = info["identity"]
    reader = open_dataset(identity["dataset"], identity["root"])
    if reader.frame_id(record["index"]) != record["frame_id"]:
        raise ValueError(f"--run: frame {record['index']} of {identity['dataset']} at {identity['root']} is now "
                         f"{reader.frame_id(record['index'])!r}, not {record['frame_id']!r}; the dataset changed")
    labels = read_label_png(Path(record.get("run_dir", run_dir)) / record["prediction"])
    return reader[record["index"]], labels, record, info


def _masks(args, scene) -> tuple:
    """(labels, description, is_standin) for --scene / --rgb: ground truth or the pipeline's masks."""
    if args.ground_truth:
        if scene.labels is None:
            raise ValueError(f"--ground-truth: scene {scene.name!r} has no labels")
        return scene.labels, "ground-truth labels", False
    model = ZISVFM(PipelineConfig(backend=args.backend))
    result = model.segment(scene.rgb, scene.depth)
    return result.labels, f"predicted by ZISVFM: {model.backends.label()}", model.is_standin


def _load_frame(args) -> tuple:
    """(scene, stored labels or None, provenance) from the command's source arguments."""
    if args.run is not None:
        scene, labels, record, info = _stored_frame(args.run, args.frame)
        source = {"run": str(args.run), "frame_id": record["frame_id"], "index": record["index"],
                  "method": record.get("method"), "config_hash": record.get("config_hash")}
        return scene, labels, dict(source, masks=f"stored prediction ({info.get('backend')})",
                                   is_standin=bool(record.get("is_standin")))
    if args.ground_truth and args.rgb is not None:
        raise ValueError("--ground-truth: your own frame has no labels here; use --scene or --run")
    if args.rgb is not None:
        if args.depth is None:
            raise ValueError("--depth: needed with --rgb (depth in millimetres, 0 = hole)")
        scene = load_scene(args.rgb, args.depth, depth_scale=args.depth_scale)
        source = {"rgb": str(args.rgb), "depth": str(args.depth)}
    else:
        scene = _named_scene(args.scene)
        source = {"scene": scene.name, "dataset": scene.source.dataset}
    return scene, None, source


def _export(args) -> tuple:
    """Write the command's files; (path, clouds, provenance, intrinsics) for the report."""
    if args.run is None and args.frame is not None:
        raise ValueError("--frame: only with --run")
    if args.rgb is None and args.depth is not None:
        raise ValueError("--depth: only with --rgb (your own frame)")
    scene, labels, provenance = _load_frame(args)
    intrinsics = parse_intrinsics(args.K) if args.K else scene.intrinsics
    require_intrinsics(intrinsics, args.assume_default_intrinsics, scene.rgb.shape)  # before the segmentation
    if labels is None:
        labels, masks, standin = _masks(args, scene)
        provenance.update(masks=masks, is_standin=bool(standin))
    data = contact_graspnet_input(scene.rgb, scene.depth, intrinsics, labels, rgb_order=args.rgb_order,
                                  allow_default_intrinsics=args.assume_default_intrinsics)
    provenance.update(intrinsics={"fx": intrinsics.fx, "fy": intrinsics.fy, "cx": intrinsics.cx,
                                  "cy": intrinsics.cy, "defaulted": bool(intrinsics.defaulted),
                                  "from": "--K" if args.K else "the scene"},
                      depth_unit="m", rgb_channel_order=args.rgb_order, n_objects=int(data["segmap"].max()),
                      reader="Contact-GraspNet inference.py --np_path (np.load(..., allow_pickle=True).item())")
    path = save_contact_graspnet_input(args.out, data, provenance)
    clouds = object_clouds(data["segmap"], scene.depth, intrinsics, rgb=scene.rgb,
                           allow_default_intrinsics=args.assume_default_intrinsics)
    if args.ply:
        write_ply(args.ply, clouds, comment=provenance["masks"].splitlines()[0])
    return path, clouds, provenance, intrinsics


def export_main(argv=None) -> int:
    """Entry point of ``export-grasp-input``.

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
    for i, arg in enumerate(argv[:-1]):  # --K -570,...: argparse would take the value for an option
        if arg == "--K" and argv[i + 1].startswith("-"):
            argv[i: i + 2] = [f"--K={argv[i + 1]}"]
            break
    args = export_parser().parse_args(argv)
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
