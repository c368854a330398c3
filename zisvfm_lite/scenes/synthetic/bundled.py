"""The bundled scenes in ``data/``: regenerate them from their seeds, or check them bit for bit."""
from __future__ import annotations

import argparse
import hashlib
import json
import time
from pathlib import Path

import numpy as np

from ...paths import data_dir
from ..scene import Scene, read_depth, read_label, read_rgb, save_scene
from .primitives import CX, CY, FX, FY, HEIGHT, WIDTH
from .raycast import render
from .recipes import BUNDLED, GENERATOR_VERSION, RECIPES, generate_scene, make_spec


def _default_data_dir() -> Path:
    return data_dir()                       # the one setting that says where data/ is (zisvfm_lite.paths)


def array_digest(array: np.ndarray) -> str:
    """sha256 of an array's values (little-endian, C order), independent of the PNG encoder.

    Parameters
    ----------
    array : numpy.ndarray
        Any array.

    Returns
    -------
    str
        Hex sha256 digest of the values.
    """
    array = np.ascontiguousarray(array)
    little = array.astype(array.dtype.newbyteorder("<"), copy=False)
    return hashlib.sha256(little.tobytes()).hexdigest()


def bundled_arrays(name: str) -> dict[str, np.ndarray]:
    """The exact arrays of bundled scene ``name`` as written to ``data/`` (rgb, depth uint16, label uint8).

    Parameters
    ----------
    name : str
        One of ``BUNDLED``.

    Returns
    -------
    dict
        ``rgb`` (H, W, 3) uint8, ``depth`` (H, W) uint16 mm, ``label`` (H, W) uint8.
    """
    if name not in BUNDLED:
        raise ValueError(f"name: expected one of {sorted(BUNDLED)}, got {name!r}")
    recipe, seed = BUNDLED[name]
    out = render(make_spec(recipe, seed))
    return {"rgb": out["rgb"], "depth": out["depth"], "label": out["labels"].astype(np.uint8)}


def regenerate_bundled(out_dir=None, names=None, verbose: bool = False) -> dict:
    """Render the bundled scenes and write ``<name>_{rgb,depth,label}.png`` and ``scenes.json``.

    out_dir: target folder (default: the repository's ``data/``). names: subset of
    ``BUNDLED`` (default all). Returns the manifest (also written as ``scenes.json``),
    with seeds, generator version, object counts and array digests (sha256 of the pixel
    values, so they do not depend on the PNG encoder; the file sizes do).

    Parameters
    ----------
    out_dir : path or None
        Target folder (default: the repository's ``data/``).
    names : list of str or None
        Subset of ``BUNDLED`` (default all).
    verbose : bool
        Print one line per scene.

    Returns
    -------
    dict
        The manifest written as ``scenes.json``.
    """
    out_dir = Path(out_dir) if out_dir is not None else _default_data_dir()
    out_dir.mkdir(parents=True, exist_ok=True)
    names = list(BUNDLED) if names is None else list(names)
    entries = []
    for name in names:
        recipe, seed = BUNDLED[name]
        start = time.perf_counter()
        spec = make_spec(recipe, seed)
        arrays = bundled_arrays(name)
        seconds = time.perf_counter() - start
        scene = Scene(rgb=arrays["rgb"], depth=arrays["depth"].astype(np.float32), labels=arrays["label"],
                      intrinsics=spec.intrinsics, name=name)
        paths = save_scene(scene, out_dir, name)
        entry = {
            "name": name, "recipe": recipe, "seed": seed, "width": spec.width, "height": spec.height,
            "num_objects": scene.num_objects, "designed_objects": spec.designed_objects,
            "description": spec.description, "exercises": spec.exercises, "sensor": spec.sensor,
            "holes_percent": round(100.0 * float(np.mean(arrays["depth"] == 0)), 2),
            "files": {key: path.name for key, path in paths.items()},
            "bytes": {key: path.stat().st_size for key, path in paths.items()},
            "sha256": {key: array_digest(arrays[key]) for key in ("rgb", "depth", "label")},
        }
        entries.append(entry)
        if verbose:
            total = sum(entry["bytes"].values()) / 1024
            print(f"{name:28s} seed {seed}: {scene.num_objects:2d} objects, {total:7.1f} KiB, {seconds:5.2f} s")
    manifest_path = out_dir / "scenes.json"
    previous = {}
    if manifest_path.is_file() and set(names) != set(BUNDLED):
        previous = {e["name"]: e for e in json.loads(manifest_path.read_text()).get("scenes", [])}
    merged = {**previous, **{e["name"]: e for e in entries}}
    manifest = {
        "generator": "zisvfm_lite.scenes.synthetic", "generator_version": GENERATOR_VERSION,
        "regenerate": "python -m zisvfm_lite.scenes.synthetic --regenerate",
        "camera": {"fx": FX, "fy": FY, "cx": CX, "cy": CY, "width": WIDTH, "height": HEIGHT},
        "conventions": {"depth": "uint16 millimetres, 0 = hole", "label": "uint8, 0 = not an object, 1..K objects",
                        "rgb": "8-bit RGB"},
        "scenes": [merged[n] for n in BUNDLED if n in merged],
    }
    manifest_path.write_text(json.dumps(manifest, indent=2) + "\n")
    return manifest


def check_bundled(data_dir=None, names=None) -> list[str]:
    """Regenerate bundled scenes in memory and compare with the PNGs in ``data_dir``.

    Returns a list of problems (empty when every array matches bit for bit).

    Parameters
    ----------
    data_dir : path or None
        Folder with the PNGs (default: the repository's ``data/``).
    names : list of str or None
        Subset of ``BUNDLED`` (default all).

    Returns
    -------
    list of str
        The problems found (empty when every array matches bit for bit).
    """
    data_dir = Path(data_dir) if data_dir is not None else _default_data_dir()
    problems = []
    for name in (list(BUNDLED) if names is None else names):
        arrays = bundled_arrays(name)
        stored = {"rgb": read_rgb(data_dir / f"{name}_rgb.png"),
                  "depth": read_depth(data_dir / f"{name}_depth.png").astype(np.uint16),
                  "label": read_label(data_dir / f"{name}_label.png").astype(np.uint8)}
        for key in ("rgb", "depth", "label"):
            if stored[key].shape != arrays[key].shape or not np.array_equal(stored[key], arrays[key]):
                differing = (int(np.sum(np.any(stored[key] != arrays[key], axis=-1) if key == "rgb"
                                        else stored[key] != arrays[key]))
                             if stored[key].shape == arrays[key].shape else "shape")
                problems.append(f"{name}: {key} differs from the regenerated array ({differing} pixels)")
    return problems


def main(argv=None) -> int:
    """Command line of ``python -m zisvfm_lite.scenes.synthetic`` (``--regenerate``, ``--check``, ``--recipe``).

    Parameters
    ----------
    argv : list of str or None
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status (0 = success).
    """
    parser = argparse.ArgumentParser(prog="python -m zisvfm_lite.scenes.synthetic",
                                     description="Render the seeded synthetic RGB-D scenes with exact labels.")
    parser.add_argument("--regenerate", action="store_true", help="rewrite the bundled scenes (default: data/)")
    parser.add_argument("--check", action="store_true", help="regenerate in memory and compare with data/")
    parser.add_argument("--out", type=Path, default=None, help="output folder")
    parser.add_argument("--recipe", choices=sorted(RECIPES), help="render one recipe instead")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--size", type=int, nargs=2, metavar=("W", "H"), default=None)
    args = parser.parse_args(argv)
    if args.recipe:
        start = time.perf_counter()
        scene = generate_scene(args.recipe, args.seed, args.size, name=f"{args.recipe}_{args.seed}")
        out = args.out or Path(".")
        save_scene(scene, out)
        print(f"{scene!r} written to {out} in {time.perf_counter() - start:.2f} s")
        return 0
    if args.check:
        problems = check_bundled(args.out)
        print("\n".join(problems) if problems else "all bundled scenes regenerate bit for bit")
        return 1 if problems else 0
    if args.regenerate:
        start = time.perf_counter()
        regenerate_bundled(args.out, verbose=True)
        print(f"done in {time.perf_counter() - start:.1f} s")
        return 0
    parser.print_help()
    return 2

