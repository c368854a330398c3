"""Seeded synthetic RGB-D scenes with exact instance labels (the bundled scenes in ``data/``).

A tiny analytic ray caster: one ray per pixel through a pinhole camera (fx = fy = 570,
cx = 319.5, cy = 239.5 at 640x480), intersected in closed form with boxes, cylinders,
spheres, ellipsoids and planes; the nearest hit (a z-buffer) gives the depth and the
instance label, so the labels are exact by construction. Shading is Lambert with one
directional light, cast shadows and an ambient term; every object has its own colour and
a solid texture (stripes, checks, value noise, wood) so that RGB carries edges that depth
lacks (two stacked boxes of the same size, a card 2 mm thick) and depth carries edges that
RGB lacks (a box painted like the table).

Bundled scenes (each exercises a part of the paper):

* ``tabletop_stacked``: boxes, cylinders and spheres on a table, a box stacked on a box and
  objects touching (union masks of Algorithm 1, occlusion / stacking failure cases, Sec. IV-E).
* ``cabinet_two_levels``: a cabinet with objects on two shelves and an open drawer below
  (hierarchical scenes in the spirit of HIOD, Sec. IV-B).
* ``tabletop_structured_light``: a tabletop seen by a simulated structured-light camera:
  projector shadows (holes beside object edges), disparity quantisation and noise growing
  with depth squared, dropouts at depth edges and on a reflective bag (Sec. IV-E, row 3).
* ``flat_and_thin``: a pen, a card, a book lying flat, two cereal boxes stacked flat, a long
  keyboard-like box and a box painted like the table (Sec. IV-E, rows 2 and 4).
* ``floor_clutter``: a dozen small objects on the floor, OCID-style, placed at random from the
  seed, some touching.

Not bundled, the stand-ins' tuning set ``STRESS`` (:mod:`.stress`): ``household_clutter``
(seeds 0-3) and ``fruit_on_dark_table`` (seeds 0-2), the cases real tabletop frames show.

Regenerate them (bit for bit) with::

    python -m zisvfm_lite scenes --regenerate            # rewrites data/
    python -m zisvfm_lite scenes --check-bundled         # regenerates in memory, compares
    python -m zisvfm_lite scenes --recipe floor_clutter --seed 7 --out /tmp/mine

or call :func:`regenerate_bundled` / :func:`generate_scene`.

Modules: :mod:`.primitives` (platform-independent maths and random numbers, materials,
primitives, :class:`SceneSpec`), :mod:`.raycast` (:func:`render`, the sensor model),
:mod:`.stress` (the tuning set's recipes) and :mod:`.recipes` (the other seeded scene
recipes, and the scenes in ``data/``: regenerate / check).

Reproducibility: the per-pixel arithmetic uses only +, -, *, /, sqrt, floor, min and max
(IEEE-exact in numpy on every platform), never sin / cos / exp / pow (whose last bit can
differ between libm / SIMD builds), and no BLAS reductions. Angles are turned into cos / sin
by a fixed Taylor series in plain Python floats. Random numbers come from the raw 64-bit
output of numpy's PCG64 bit generator, whose stream is stable across numpy versions,
converted with exact integer and float operations. Depth is quantised to whole millimetres
and colours to uint8 before writing.
"""
from .primitives import (CX, CY, FX, FY, HEIGHT, PALETTE, TEXTURES, WIDTH, Box, Cylinder, Ellipsoid, Material, Plane,
                         SceneObject, SceneSpec, Sphere, _cos_sin_deg, value_noise)
from .raycast import camera_frame, render
from .recipes import (BUNDLED, GENERATOR_VERSION, RECIPES, STRESS, array_digest, bundled_arrays, check_bundled,
                      generate_scene, make_spec, regenerate_bundled)

__all__ = ["BUNDLED", "RECIPES", "STRESS", "GENERATOR_VERSION", "WIDTH", "HEIGHT", "FX", "FY", "CX", "CY", "PALETTE",
           "TEXTURES", "Material", "Plane", "Box", "Cylinder", "Ellipsoid", "Sphere", "SceneObject", "SceneSpec",
           "camera_frame", "render", "make_spec", "generate_scene", "array_digest", "bundled_arrays",
           "regenerate_bundled", "check_bundled", "value_noise"]
