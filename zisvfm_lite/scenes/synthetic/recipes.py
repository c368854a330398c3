"""Scene recipes: seeded functions that build a :class:`~.primitives.SceneSpec`, and the bundled
scenes in ``data/``: regenerate them from their seeds, or check them bit for bit."""
from __future__ import annotations

import hashlib
import json
import math
import time
from pathlib import Path

import numpy as np

from ...constants import data_dir as _data_dir
from ..scene import Scene, SceneSource, read_depth, read_label, read_rgb, save_scene
from .primitives import (CX, CY, FX, FY, HEIGHT, WIDTH, Box, Cylinder, Ellipsoid, Material, SceneObject, SceneSpec,
                         Sphere, _cos_sin_deg, _Materials, _noise, _Rand, _room, _table, _wood)
from .raycast import render
from .stress import recipe_fruit_on_dark_table, recipe_household_clutter

GENERATOR_VERSION = 1


def _along(base, yaw: float, dx: float, dy: float = 0.0):
    """The point ``base`` + dx along the yaw frame's x axis + dy along its y axis (xy only)."""
    cs, sn = _cos_sin_deg(yaw)
    return (base[0] + cs * dx - sn * dy, base[1] + sn * dx + cs * dy)


def recipe_tabletop_stacked(seed: int) -> SceneSpec:
    """Boxes, cylinders and spheres on a table; one box stacked on another, objects touching.

    Parameters
    ----------
    seed : int
        The seed (integer >= 0); every random choice of the recipe comes from it.

    Returns
    -------
    SceneSpec
        The scene description; :func:`render` turns it into images.
    """
    rng = _Rand(seed)
    mats = _Materials(rng)
    j = lambda s=10.0: rng.uniform(-s, s)  # noqa: E731 - small seeded jitter
    objects = _room(rng, -760.0, 1400.0) + [_table(rng)]
    yaw_a = 15.0 + j(8.0)
    a_center = (-190.0 + j(), 40.0 + j())
    a_half = (70.0, 45.0, 55.0)
    objects.append(SceneObject([Box((*a_center, 55.0), a_half, mats.object(), yaw_a)], 1, "box (bottom of stack)"))
    b_center = _along(a_center, yaw_a, j(12.0), j(6.0))
    b_box = Box((*b_center, 110.0 + 30.0), (48.0, 34.0, 30.0), mats.object(), yaw_a + 25.0 + j(8.0))
    objects.append(SceneObject([b_box], 2, "box stacked on box 1"))
    c_xy = _along(a_center, yaw_a, a_half[0] + 35.0, j(15.0))  # touches the +x face of box 1
    objects.append(SceneObject([Cylinder((*c_xy, 60.0), 35.0, 60.0, mats.object("stripes"))], 3,
                               "can touching box 1"))
    objects.append(SceneObject([Sphere((60.0 + j(), -80.0 + j(), 45.0), 45.0, mats.object())], 4, "ball"))
    yaw_e = -20.0 + j(10.0)
    e_center = (230.0 + j(), 120.0 + j())
    objects.append(SceneObject([Cylinder((*e_center, 30.0), 30.0, 80.0, mats.object(), yaw=yaw_e)], 5,
                               "can lying on its side"))
    # Sphere of radius 32 resting on the table and touching the lying cylinder (radius 30).
    reach = math.sqrt(62.0 * 62.0 - 2.0 * 2.0)  # centre distance 30 + 32, height difference 2
    f_xy = _along(e_center, yaw_e, 20.0 + j(15.0), -reach)
    objects.append(SceneObject([Sphere((*f_xy, 32.0), 32.0, mats.object())], 6, "ball touching the lying can"))
    objects.append(SceneObject([Box((20.0 + j(), 190.0 + j(), 20.0), (80.0, 55.0, 20.0), mats.object(),
                                    5.0 + j(15.0))], 7, "flat box"))
    objects.append(SceneObject([Cylinder((-40.0 + j(), -170.0 + j(), 50.0), 40.0, 50.0, mats.object())], 8, "mug"))
    return SceneSpec("tabletop_stacked", "tabletop_stacked", seed, (0.0, -600.0, 560.0), (0.0, 30.0, 30.0),
                     objects, description="8 objects on a wooden table: a box stacked on a box, a can touching "
                     "a box, a ball touching a lying can",
                     exercises=["Algorithm 1 union masks (stack, touching pairs)", "occlusion",
                                "Sec. IV-E stacked / touching failure cases"])


def recipe_cabinet_two_levels(seed: int) -> SceneSpec:
    """A cabinet with objects on two shelves and an open drawer (HIOD-like hierarchy).

    Parameters
    ----------
    seed : int
        The seed (integer >= 0); every random choice of the recipe comes from it.

    Returns
    -------
    SceneSpec
        The scene description; :func:`render` turns it into images.
    """
    rng = _Rand(seed)
    mats = _Materials(rng)
    j = lambda s=10.0: rng.uniform(-s, s)  # noqa: E731
    objects = _room(rng, 0.0, 420.0)
    cab = _noise(rng, (0.93, 0.91, 0.86), (0.84, 0.82, 0.76), 40.0, 0.5)
    objects.append(SceneObject([
        Box((-391.0, 200.0, 500.0), (9.0, 200.0, 500.0), cab), Box((391.0, 200.0, 500.0), (9.0, 200.0, 500.0), cab),
        Box((0.0, 391.0, 500.0), (382.0, 9.0, 500.0), cab), Box((0.0, 200.0, 991.0), (400.0, 200.0, 9.0), cab),
        Box((0.0, 200.0, 20.0), (382.0, 200.0, 20.0), cab),
        Box((0.0, 200.0, 291.0), (382.0, 191.0, 9.0), cab),   # lower shelf, top at z = 300
        Box((0.0, 200.0, 631.0), (382.0, 191.0, 9.0), cab),   # upper shelf, top at z = 640
    ], 0, "cabinet"))
    drawer_mat = _wood(rng.integer(0, 1 << 30), (0.70, 0.55, 0.38), (0.55, 0.40, 0.26))
    objects.append(SceneObject([
        Box((0.0, -40.0, 56.0), (360.0, 280.0, 6.0), drawer_mat),         # bottom (y -320..240), top at z = 62
        Box((0.0, -311.0, 125.0), (380.0, 9.0, 85.0), drawer_mat),        # front panel, z 40..210
        Box((-351.0, -40.0, 126.0), (9.0, 280.0, 64.0), drawer_mat),      # side walls, z 62..190
        Box((351.0, -40.0, 126.0), (9.0, 280.0, 64.0), drawer_mat),
        Box((0.0, 231.0, 126.0), (342.0, 9.0, 64.0), drawer_mat),
        Box((0.0, -326.0, 170.0), (70.0, 6.0, 9.0), Material((0.25, 0.25, 0.27), specular=0.4)),  # handle
    ], 0, "drawer"))
    # In the open drawer (its floor is at z = 62).
    objects.append(SceneObject([Box((-150.0 + j(), -170.0 + j(), 62.0 + 55.0), (60.0, 40.0, 55.0), mats.object(),
                                    10.0 + j(10.0))], 1, "box in the drawer"))
    objects.append(SceneObject([Sphere((130.0 + j(), -160.0 + j(), 62.0 + 48.0), 48.0, mats.object())], 2,
                               "ball in the drawer"))
    # Lower shelf (z = 300): a bottle touching a box, and a ball.
    bottle_x = -210.0 + j()
    objects.append(SceneObject([Cylinder((bottle_x, 170.0, 300.0 + 110.0), 35.0, 110.0, mats.object("stripes"))],
                               3, "bottle"))
    objects.append(SceneObject([Box((bottle_x + 35.0 + 70.0, 170.0 + j(8.0), 300.0 + 80.0), (70.0, 50.0, 80.0),
                                    mats.object())], 4, "box touching the bottle"))
    objects.append(SceneObject([Sphere((210.0 + j(), 150.0 + j(), 300.0 + 50.0), 50.0, mats.object())], 5, "ball"))
    # Upper shelf (z = 640): a box stacked on a box, and a can.
    base = (-120.0 + j(), 200.0 + j())
    objects.append(SceneObject([Box((*base, 640.0 + 60.0), (90.0, 60.0, 60.0), mats.object(), j(6.0))], 6,
                               "box (bottom of stack)"))
    objects.append(SceneObject([Box((base[0] + j(15.0), base[1] + j(8.0), 760.0 + 35.0), (60.0, 45.0, 35.0),
                                    mats.object(), 15.0 + j(10.0))], 7, "box stacked on box 6"))
    objects.append(SceneObject([Cylinder((190.0 + j(), 170.0 + j(), 640.0 + 70.0), 40.0, 70.0, mats.object())], 8,
                               "can"))
    return SceneSpec("cabinet_two_levels", "cabinet_two_levels", seed, (60.0, -1100.0, 1250.0), (0.0, 120.0, 430.0),
                     objects, light_direction=(-0.3, -1.0, 0.9), ambient=0.35,
                     description="8 objects in a cabinet: two shelves and an open drawer below (support surfaces "
                     "at three heights)",
                     exercises=["hierarchical multi-plane scene (HIOD)", "objects inside a drawer",
                                "stacked objects inside furniture"])


def recipe_tabletop_structured_light(seed: int) -> SceneSpec:
    """A tabletop seen through a simulated structured-light depth camera (noise and holes).

    Parameters
    ----------
    seed : int
        The seed (integer >= 0); every random choice of the recipe comes from it.

    Returns
    -------
    SceneSpec
        The scene description; :func:`render` turns it into images.
    """
    rng = _Rand(seed)
    mats = _Materials(rng)
    j = lambda s=10.0: rng.uniform(-s, s)  # noqa: E731
    objects = _room(rng, -760.0, 1400.0) + [_table(rng)]
    bag = _noise(rng, (0.20, 0.22, 0.30), (0.35, 0.38, 0.50), 30.0, 0.6, specular=0.8, reflective_holes=True)
    objects.append(SceneObject([Ellipsoid((-160.0 + j(), 60.0 + j(), 60.0), (110.0, 70.0, 60.0), bag, 20.0 + j(10.0))],
                               1, "shiny bag (depth drops out on its highlights)"))
    objects.append(SceneObject([Box((60.0 + j(), 170.0 + j(), 140.0), (95.0, 35.0, 140.0), mats.object("stripes"),
                                    -10.0 + j(6.0))], 2, "tall cereal box (projector shadow beside it)"))
    objects.append(SceneObject([Cylinder((160.0 + j(), -40.0 + j(), 60.0), 33.0, 60.0, mats.object())], 3, "can"))
    objects.append(SceneObject([Sphere((-10.0 + j(), -130.0 + j(), 40.0), 40.0, mats.object())], 4, "ball"))
    objects.append(SceneObject([Box((250.0 + j(), 90.0 + j(), 25.0), (40.0, 30.0, 25.0), mats.object(), j(30.0))], 5,
                               "small box"))
    yaw = 60.0 + j(10.0)
    objects.append(SceneObject([Cylinder((-250.0 + j(), -140.0 + j(), 25.0), 25.0, 90.0, mats.object(),
                                         yaw=yaw)], 6, "lying tube"))
    return SceneSpec("tabletop_structured_light", "tabletop_structured_light", seed, (-80.0, -650.0, 600.0),
                     (0.0, 60.0, 30.0), objects, sensor="structured_light",
                     description="6 objects on a table, depth from a simulated structured-light camera: projector "
                     "shadows, z^2 noise, disparity steps, edge dropouts, holes on a shiny bag",
                     exercises=["depth noise and holes at object edges", "reflective surface (Sec. IV-E row 3)",
                                "noise masks from the depth image in stage 1"])


def recipe_flat_and_thin(seed: int) -> SceneSpec:
    """Flat and thin objects: a pen, a card, a book, two cereal boxes stacked flat, a keyboard.

    Parameters
    ----------
    seed : int
        The seed (integer >= 0); every random choice of the recipe comes from it.

    Returns
    -------
    SceneSpec
        The scene description; :func:`render` turns it into images.
    """
    rng = _Rand(seed)
    mats = _Materials(rng)
    j = lambda s=8.0: rng.uniform(-s, s)  # noqa: E731
    table = _table(rng)
    objects = _room(rng, -760.0, 1400.0) + [table]
    yaw = 25.0 + j(10.0)
    objects.append(SceneObject([Cylinder((-120.0 + j(), -130.0 + j(), 5.0), 5.0, 70.0,
                                         Material((0.10, 0.18, 0.55), specular=0.3), yaw=yaw)], 1,
                               "pen (radius 5 mm)"))
    objects.append(SceneObject([Box((-140.0 + j(), 140.0 + j(), 12.0), (105.0, 75.0, 12.0), mats.object("stripes"),
                                    -8.0 + j(4.0))], 2, "book lying flat (24 mm)"))
    objects.append(SceneObject([Box((90.0 + j(), -110.0 + j(), 1.0), (43.0, 27.0, 1.0), Material((0.95, 0.95, 0.93)),
                                    30.0 + j(10.0))], 3, "card (2 mm thick)"))
    yaw = 5.0 + j(3.0)
    base = (170.0 + j(), 165.0 + j())
    objects.append(SceneObject([Box((*base, 30.0), (150.0, 100.0, 30.0), mats.object(), yaw)], 4,
                               "cereal box lying flat"))
    objects.append(SceneObject([Box((*base, 90.0), (150.0, 100.0, 30.0), mats.object(), yaw)], 5,
                               "identical cereal box stacked exactly on top (one flat surface in depth)"))
    objects.append(SceneObject([Box((-330.0 + j(), 150.0 + j(), 15.0), (220.0, 70.0, 15.0),
                                    Material((0.22, 0.22, 0.24), (0.55, 0.55, 0.58), "checker", 18.0), 85.0 + j(3.0))],
                               6, "keyboard pointing away from the camera (depth varies along it)"))
    objects.append(SceneObject([Box((-40.0 + j(), -20.0 + j(), 20.0), (60.0, 60.0, 20.0), table.primitives[0].material,
                                    j(20.0))], 7, "box with the table's own wood texture (depth-only cue)"))
    return SceneSpec("flat_and_thin", "flat_and_thin", seed, (0.0, -560.0, 680.0), (-20.0, 90.0, 0.0), objects,
                     description="7 flat or thin objects: pen, card, book, two cereal boxes stacked flat, keyboard, "
                     "a table-coloured box",
                     exercises=["thin and flat objects (Sec. IV-E rows 2 and 4)", "RGB-only cues (card, stacked boxes)",
                                "depth-only cue (table-coloured box)", "elongated object"])


def _free(placed, x: float, y: float, radius: float) -> bool:
    """Whether a footprint circle at (x, y) stays on the visible floor and clear of ``placed``."""
    if abs(x) > 360.0 or y < -230.0 or y > 300.0:
        return False
    return all((x - qx) * (x - qx) + (y - qy) * (y - qy) >= (radius + qr) * (radius + qr) - 1e-6
               for qx, qy, qr in placed)


def recipe_floor_clutter(seed: int, n_objects: int = 12) -> SceneSpec:
    """Small objects on the floor placed at random from the seed (OCID-like), some touching.

    Parameters
    ----------
    seed : int
        The seed (integer >= 0); every random choice of the recipe comes from it.
    n_objects : int
        How many objects to scatter on the floor.

    Returns
    -------
    SceneSpec
        The scene description; :func:`render` turns it into images.
    """
    rng = _Rand(seed)
    mats = _Materials(rng)
    objects = _room(rng, 0.0, 2500.0)
    placed: list[tuple[float, float, float]] = []  # (x, y, footprint radius)
    label = attempts = 0
    while label < n_objects and attempts < 2000:
        attempts += 1
        kind = ("box", "cylinder", "sphere", "lying")[rng.integer(0, 4)]
        if kind == "box":
            half = (rng.uniform(25.0, 65.0), rng.uniform(20.0, 45.0), rng.uniform(15.0, 60.0))
            radius = math.sqrt(half[0] * half[0] + half[1] * half[1])
        elif kind == "cylinder":
            cyl_r, cyl_h = rng.uniform(20.0, 40.0), rng.uniform(25.0, 70.0)
            radius = cyl_r
        elif kind == "sphere":
            radius = rng.uniform(22.0, 45.0)
        else:
            cyl_r, cyl_h = rng.uniform(12.0, 25.0), rng.uniform(40.0, 80.0)
            radius = math.sqrt(cyl_h * cyl_h + cyl_r * cyl_r)
        if placed and rng.random() < 0.35:  # touch a previous object: footprints tangent (balls and cans touch)
            px, py, pr = placed[rng.integer(0, len(placed))]
            c, s = _cos_sin_deg(rng.uniform(-180.0, 180.0))
            x, y = px + (pr + radius) * c, py + (pr + radius) * s
        else:
            x, y = rng.uniform(-330.0, 330.0), rng.uniform(-200.0, 260.0)
        if not _free(placed, x, y, radius):
            continue
        label += 1
        mat, yaw = mats.object(), rng.uniform(-90.0, 90.0)
        if kind == "box":
            prim = Box((x, y, half[2]), half, mat, yaw)
        elif kind == "sphere":
            prim = Sphere((x, y, radius), radius, mat)
        else:  # a "cylinder" stands on its end, a "lying" one lies on its side at yaw
            standing = kind == "cylinder"
            prim = Cylinder((x, y, cyl_h if standing else cyl_r), cyl_r, cyl_h, mat, yaw=None if standing else yaw)
        objects.append(SceneObject([prim], label, kind))
        placed.append((x, y, radius))
    return SceneSpec("floor_clutter", "floor_clutter", seed, (0.0, -480.0, 700.0), (0.0, 40.0, 0.0), objects,
                     light_direction=(0.3, -0.5, 1.0),
                     description=f"{label} small objects on the floor at seeded random places, some touching",
                     exercises=["dense clutter (OCID-like)", "many small objects (attention spread, Sec. IV-C)"])


RECIPES = {f.__name__.removeprefix("recipe_"): f for f in (
    recipe_tabletop_stacked, recipe_cabinet_two_levels, recipe_tabletop_structured_light, recipe_flat_and_thin,
    recipe_floor_clutter, recipe_household_clutter, recipe_fruit_on_dark_table)}

#: The stand-ins' tuning set (not bundled): name -> (recipe, seed); see :mod:`.stress`.
STRESS = {**{f"household_clutter_{seed}": ("household_clutter", seed) for seed in range(4)},
          **{f"fruit_on_dark_table_{seed}": ("fruit_on_dark_table", seed) for seed in range(3)}}

#: The scenes committed under ``data/``: name -> (recipe, seed); each is its recipe's scene for seeds 1-5.
BUNDLED = {name: (name, seed) for seed, name in enumerate(
    ("tabletop_stacked", "cabinet_two_levels", "tabletop_structured_light", "flat_and_thin", "floor_clutter"), 1)}


def make_spec(recipe: str, seed: int, size: tuple[int, int] | None = None, **kwargs) -> SceneSpec:
    """The :class:`SceneSpec` of ``recipe`` for ``seed``; ``size`` = (width, height) rescales the
    camera (intrinsics scale with it, so the view is the same at a lower resolution).

    Parameters
    ----------
    recipe : str
        One of ``RECIPES``.
    seed : int
        Integer >= 0.
    size : (width, height) or None
        Rescaled camera (default 640x480).
    **kwargs
        Passed to the recipe.

    Returns
    -------
    SceneSpec
    """
    if recipe not in RECIPES:
        raise ValueError(f"recipe: expected one of {sorted(RECIPES)}, got {recipe!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed: expected an integer >= 0, got {seed!r}")
    spec = RECIPES[recipe](int(seed), **kwargs)
    if size is not None:
        width, height = (int(s) for s in size)
        if width < 8 or height < 8:
            raise ValueError(f"size: expected (width, height) of at least 8 pixels, got {size!r}")
        spec.width, spec.height = width, height
    return spec


def generate_scene(recipe: str, seed: int = 0, size: tuple[int, int] | None = None, name: str | None = None,
                   **kwargs) -> Scene:
    """Render one synthetic scene as a :class:`Scene` (exact labels, known intrinsics).

    recipe: one of ``RECIPES`` (see the module docstring); seed: integer >= 0; size:
    optional (width, height), default 640x480 (use e.g. (160, 120) for fast tests).
    Extra keyword arguments go to the recipe (``floor_clutter`` takes ``n_objects``).

    Parameters
    ----------
    recipe : str
        One of ``RECIPES``.
    seed : int
        Integer >= 0.
    size : (width, height) or None
        Image size (default 640x480).
    name : str or None
        The scene's name (default: the recipe's).
    **kwargs
        Passed to the recipe.

    Returns
    -------
    Scene
        RGB, depth (float32 mm), exact labels and intrinsics.
    """
    spec = make_spec(recipe, seed, size, **kwargs)
    out = render(spec)
    return Scene(rgb=out["rgb"], depth=out["depth"].astype(np.float32), labels=out["labels"],
                 intrinsics=spec.intrinsics, name=name or spec.name,
                 source=SceneSource("synthetic", f"{recipe}?seed={seed}&v={GENERATOR_VERSION}"))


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


def _manifest_entry(spec, scene: Scene, arrays: dict, paths: dict) -> dict:
    """The ``scenes.json`` entry of one written scene (seed, counts, files, array digests)."""
    return {
        "name": scene.name, "recipe": spec.recipe, "seed": spec.seed, "width": spec.width, "height": spec.height,
        "num_objects": scene.num_objects, "designed_objects": spec.designed_objects,
        "description": spec.description, "exercises": spec.exercises, "sensor": spec.sensor,
        "holes_percent": round(100.0 * float(np.mean(arrays["depth"] == 0)), 2),
        "files": {key: path.name for key, path in paths.items()},
        "bytes": {key: path.stat().st_size for key, path in paths.items()},
        "sha256": {key: array_digest(arrays[key]) for key in ("rgb", "depth", "label")},
    }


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
    out_dir = Path(out_dir) if out_dir is not None else _data_dir()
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
        entry = _manifest_entry(spec, scene, arrays, save_scene(scene, out_dir, name))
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
        "regenerate": "python -m zisvfm_lite scenes --regenerate",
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
    data_dir = Path(data_dir) if data_dir is not None else _data_dir()
    problems = []
    for name in (list(BUNDLED) if names is None else names):
        arrays = bundled_arrays(name)
        stored = {"rgb": read_rgb(data_dir / f"{name}_rgb.png"),
                  "depth": read_depth(data_dir / f"{name}_depth.png").astype(np.uint16),
                  "label": read_label(data_dir / f"{name}_label.png").astype(np.uint8)}
        for key, new in arrays.items():
            old, same_shape = stored[key], stored[key].shape == new.shape
            if not (same_shape and np.array_equal(old, new)):
                differing = int(np.sum((old != new).reshape(*new.shape[:2], -1).any(-1))) if same_shape else "shape"
                problems.append(f"{name}: {key} differs from the regenerated array ({differing} pixels)")
    return problems
