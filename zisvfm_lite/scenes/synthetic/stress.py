"""Stress recipes: the cases real tabletop frames show and the bundled scenes lack.

They are the *tuning* set of the weight-free stand-ins (``zisvfm_lite.standins``): every
parameter of the stand-ins is chosen on these seeds, never on a real frame, and then
checked on real frames. Two recipes; the first, ``household_clutter``, draws from the seed:

* a table seen at a shallow angle, so the far floor and a wall at about 9 m are in view
  (structured-light range extended to 10 m: the far depth is there, with z^2 noise of
  tens of centimetres, as in OCID frames that look across a room);
* a row of three to five touching balls of fruit size (touching objects);
* a box with a small ball resting on top (stacking);
* thin and flat objects: a pen (radius 5 mm), a book 14 mm thick, a card 2 mm thick;
* a dark box (albedo about 0.08) and a shiny bag on which the depth drops out
  (dark and reflective surfaces);
* a tall box standing, whose projector shadow and edge dropouts leave missing depth at
  object edges.

The second, ``fruit_on_dark_table`` (:func:`recipe_fruit_on_dark_table`), has what the
real OCID / HIOD frames show and the first lacks: a pile of touching fruit (two rows, not
one), balls resting on a low box that stands against a tall one, a dark box and a dark
binder on a dark grey table, a marker and a 3 mm sheet, the table's front edge with the
floor below, and a structured-light sensor whose block-matching window
(``SceneSpec.disparity_window``) smears depth edges and fills narrow valleys.

Both use a structured-light sensor calibrated to real Xtion-class frames
(:data:`CALIBRATED_NOISE_WINDOW`, :data:`CALIBRATED_SUBPIXEL`): on the smooth surfaces of
the OCID / HIOD samples neighbouring depths differ by 0-2 mm and almost never by 8 mm,
which white disparity noise quantised to 1/8 px (the bundled structured-light scene's
sensor) does not reproduce; the matching noise is therefore shared over a correlation
window and the disparity resolved finer. Their colour camera is calibrated the same way
(:data:`CALIBRATED_CHROMA_NOISE`): the real frames' colour noise on smooth surfaces is
stronger in a*, b* than in L* (pixel deviations 1.2-2.0 and 1.7-2.5 against 0.6-1.4) and
spatially correlated (what a 3 x 3 mean keeps of it: 0.55-0.68, white noise keeps 0.33),
the mark of YCbCr 4:2:0 streams and Bayer demosaicing; the generator's white +-2 jitter alone
gave 1.1-1.2 and 0.3. Cb / Cr noise of 1.5 (8-bit units) per 2 x 2 block gives about 2.0,
0.5 and, per patch, a chroma-gradient energy of 27 (real 23-35, before 11-13). Only the
sensors' statistics were matched, never a frame's content or a score.

Not bundled: render with ``generate_scene("household_clutter", seed)`` or
``generate_scene("fruit_on_dark_table", seed)``; ``STRESS`` lists the seeds of the tuning set.
"""
from __future__ import annotations

from .primitives import (Box, Cylinder, Ellipsoid, Material, SceneObject, SceneSpec, Sphere, _cos_sin_deg, _Materials,
                         _noise, _Rand, _room, _table, _wood)

#: The tuning set's sensor, calibrated to what real Xtion-class frames (OCID, HIOD) show on
#: smooth surfaces: matching noise shared over a 9 px correlation window and disparity
#: resolved to 1/32 px, so neighbouring depths differ by 0-2 mm (white noise quantised to
#: 1/8 px gave steps of 4-8 mm and a Laplacian 4x that of the real frames).
CALIBRATED_NOISE_WINDOW = 9
CALIBRATED_SUBPIXEL = 32
#: The tuning set's colour camera: Cb / Cr noise of this deviation (8-bit units) shared by each
#: 2 x 2 block (``SceneSpec.chroma_noise``), matched to the real frames' colour noise.
CALIBRATED_CHROMA_NOISE = 1.5
#: Both stress recipes' sensors, as ``SceneSpec`` fields.
_CALIBRATED_SENSORS = dict(sensor="structured_light", noise_window=CALIBRATED_NOISE_WINDOW,
                           subpixel=CALIBRATED_SUBPIXEL, chroma_noise=CALIBRATED_CHROMA_NOISE)


class _Placer:
    """Seeded rejection placement of footprints (x, y, radius) on the table, no overlaps."""

    def __init__(self, rng: _Rand, x_range=(-380.0, 380.0), y_range=(-150.0, 420.0)):
        self.rng, self.x_range, self.y_range = rng, x_range, y_range
        self.placed: list[tuple[float, float, float]] = []

    def free(self, x: float, y: float, r: float) -> bool:
        inside = self.x_range[0] + r <= x <= self.x_range[1] - r and self.y_range[0] + r <= y <= self.y_range[1] - r
        return inside and all((x - qx) ** 2 + (y - qy) ** 2 >= (r + qr) ** 2 - 1e-6 for qx, qy, qr in self.placed)

    def place(self, r: float, tries: int = 200):
        for _ in range(tries):
            x, y = self.rng.uniform(*self.x_range), self.rng.uniform(*self.y_range)
            if self.free(x, y, r):
                self.placed.append((x, y, r))
                return x, y
        return None



def _fruit_row(rng: _Rand, placer: _Placer, colours, first_label: int) -> list[SceneObject]:
    """Three to five balls in a row, each touching the previous one."""
    n = 3 + rng.integer(0, 3)
    radii = [rng.uniform(24.0, 40.0) for _ in range(n)]
    span = sum(2.0 * r for r in radii)
    start = placer.place(0.5 * span + 5.0)
    if start is None:
        return []
    c, s = _cos_sin_deg(rng.uniform(-40.0, 40.0))
    offset = -0.5 * span
    objects = []
    for k, r in enumerate(radii):
        along = offset + r
        offset += 2.0 * r
        x, y = start[0] + c * along, start[1] + s * along
        mat = _noise(rng, colours[k % len(colours)], None, 12.0, 0.3, specular=0.25)
        objects.append(SceneObject([Sphere((x, y, r), r, mat)], first_label + k, "ball touching its neighbour"))
    return objects


def _thin_things(rng: _Rand, placer: _Placer, mats, first_label: int) -> list[SceneObject]:
    out = []
    spot = placer.place(75.0)
    if spot is not None:
        out.append(SceneObject([Cylinder((*spot, 5.0), 5.0, 70.0, Material((0.85, 0.85, 0.88), specular=0.3),
                                         yaw=rng.uniform(-90.0, 90.0))], first_label, "pen (radius 5 mm)"))
    spot = placer.place(120.0)
    if spot is not None:
        out.append(SceneObject([Box((*spot, 7.0), (100.0, 70.0, 7.0), mats.object("stripes"), rng.uniform(-30, 30))],
                               first_label + 1, "book lying flat (14 mm)"))
    spot = placer.place(55.0)
    if spot is not None:
        out.append(SceneObject([Box((*spot, 1.0), (43.0, 27.0, 1.0), Material((0.95, 0.94, 0.90)),
                                    rng.uniform(-45, 45))], first_label + 2, "card (2 mm)"))
    return out


def recipe_household_clutter(seed: int) -> SceneSpec:
    """A cluttered household table with a far wall (see the module docstring).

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
    room = _room(rng, -760.0, 9000.0, ((0.50, 0.50, 0.54), (0.40, 0.40, 0.44), 40.0),
                 ((0.86, 0.86, 0.84), (0.80, 0.80, 0.78), 300.0, 0.5), 300.0, "wall at ~9 m")
    table = _table(rng, center=(0.0, 150.0), half=(700.0, 420.0))
    table.primitives[0].material = (_noise(rng, (0.90, 0.86, 0.78), (0.84, 0.80, 0.72), 50.0, 0.4)
                                    if rng.random() < 0.5 else _wood(rng.integer(0, 1 << 30)))
    objects = room + [table]
    placer = _Placer(rng)
    fruit = [(0.95, 0.55, 0.10), (0.85, 0.15, 0.12), (0.95, 0.85, 0.20), (0.45, 0.70, 0.20), (0.60, 0.20, 0.25)]
    row = _fruit_row(rng, placer, fruit, 1)
    objects += row
    label = 1 + len(row)
    spot = placer.place(80.0)
    if spot is not None:
        half = (rng.uniform(45.0, 65.0), rng.uniform(35.0, 50.0), rng.uniform(30.0, 50.0))
        objects.append(SceneObject([Box((*spot, half[2]), half, mats.object(), rng.uniform(-30, 30))], label,
                                   "box with a ball on top"))
        r = rng.uniform(18.0, 26.0)
        objects.append(SceneObject([Sphere((spot[0] + rng.uniform(-10, 10), spot[1] + rng.uniform(-8, 8),
                                            2.0 * half[2] + r), r, mats.object())], label + 1, "ball on the box"))
        label += 2
    objects += _thin_things(rng, placer, mats, label)
    label += 3
    spot = placer.place(70.0)
    if spot is not None:
        objects.append(SceneObject([Box((*spot, 35.0), (55.0, 40.0, 35.0), Material((0.08, 0.08, 0.09), specular=0.2),
                                        rng.uniform(-40, 40))], label, "dark box (albedo 0.08)"))
    label += 1
    spot = placer.place(95.0)
    if spot is not None:
        bag = _noise(rng, (0.22, 0.24, 0.32), (0.35, 0.38, 0.50), 30.0, 0.6, specular=0.8, reflective_holes=True)
        objects.append(SceneObject([Ellipsoid((*spot, 50.0), (90.0, 60.0, 50.0), bag, rng.uniform(-40, 40))], label,
                                   "shiny bag (depth drops out)"))
    label += 1
    spot = placer.place(80.0)
    if spot is not None:
        h = rng.uniform(90.0, 140.0)
        objects.append(SceneObject([Box((*spot, h), (65.0, 25.0, h), mats.object(), rng.uniform(-20, 20))], label,
                                   "tall box (projector shadow beside it)"))
    height = 480.0 + rng.uniform(-40.0, 60.0)
    target_y = 260.0 + rng.uniform(-40.0, 40.0)
    return SceneSpec("household_clutter", "household_clutter", seed, (rng.uniform(-60.0, 60.0), -820.0, height),
                     (0.0, target_y, 0.0), objects, max_range_mm=10000.0, **_CALIBRATED_SENSORS,
                     light_direction=(-0.2 + 0.4 * rng.random(), -0.5, 1.0),
                     description="household clutter on a table, far floor and a wall at ~9 m: touching balls, a "
                     "ball on a box, a pen, a book, a card, a dark box, a shiny bag, a tall box",
                     exercises=["touching and stacked objects", "thin and flat objects", "far wall at ~9 m",
                                "missing depth at edges", "dark and reflective surfaces"])



def _fruit_pile(rng: _Rand, centre, colours, first_label: int) -> list[SceneObject]:
    """Five to seven balls packed in two rows, every ball touching one or more neighbours."""
    n = 5 + rng.integer(0, 3)
    r = rng.uniform(26.0, 34.0)
    objects = []
    for k in range(n):
        row, col = divmod(k, 4)
        x = centre[0] + (2.0 * col + row) * r                # hexagonal packing: rows offset by r
        y = centre[1] + 1.7320508075688772 * row * r
        mat = _noise(rng, colours[k % len(colours)], None, 10.0, 0.35, specular=0.3)
        # Equal radii resting on the table, centres 2r apart: every neighbour is in contact.
        objects.append(SceneObject([Sphere((x, y, r), r, mat)], first_label + k, "ball in a touching pile"))
    return objects


def recipe_fruit_on_dark_table(seed: int) -> SceneSpec:
    """Fruit piles and boxes on a dark grey table whose front edge is in view.

    The cases of real OCID / HIOD frames that ``household_clutter`` lacks: a pile of
    touching balls (not a row), balls resting on a box, a low box standing against a tall
    one, dark objects (a dark box, a dark binder 30 mm thick) on a dark support, a marker
    (radius 8 mm) and a coloured sheet 3 mm thick, and the table's front edge with the
    floor below it. The depth comes from a structured-light sensor with a 7-pixel
    block-matching window, which fills the valleys between touching balls in part.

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
    grey = 0.26 + 0.08 * rng.random()
    objects = _room(rng, -760.0, 1800.0, ((0.42, 0.42, 0.45), (0.34, 0.34, 0.37), 40.0),
                    ((0.80, 0.80, 0.78), (0.72, 0.72, 0.70), 120.0, 0.5), 200.0)
    top = Box((0.0, 200.0, -20.0), (650.0, 420.0, 20.0),
              _noise(rng, (grey, grey, grey + 0.02), (grey * 0.8, grey * 0.8, grey * 0.82), 25.0, 0.5))
    objects.append(SceneObject([top], 0, "dark table, front edge in view"))
    fruit = [(0.92, 0.50, 0.10), (0.80, 0.14, 0.12), (0.90, 0.82, 0.22), (0.42, 0.66, 0.20), (0.62, 0.22, 0.28),
             (0.95, 0.70, 0.35)]
    pile = _fruit_pile(rng, (-320.0 + rng.uniform(-30, 30), -60.0 + rng.uniform(-30, 30)), fruit, 1)
    objects += pile
    label = 1 + len(pile)
    # A tall box with a low box standing against its front face, two balls on the low box.
    bx, by = 120.0 + rng.uniform(-40, 40), 240.0 + rng.uniform(-30, 30)
    tall_h, low_h = rng.uniform(100.0, 140.0), rng.uniform(35.0, 50.0)
    objects.append(SceneObject([Box((bx, by, tall_h), (110.0, 35.0, tall_h), mats.object())], label,
                               "tall box"))
    objects.append(SceneObject([Box((bx - 20.0, by - 35.0 - 45.0, low_h), (90.0, 45.0, low_h), mats.object())],
                               label + 1, "low box against the tall box"))
    for k, dx in enumerate((-60.0, 5.0)):
        r = rng.uniform(22.0, 28.0)
        objects.append(SceneObject([Sphere((bx - 20.0 + dx, by - 80.0, 2.0 * low_h + r), r,
                                           _noise(rng, fruit[(k + 2) % len(fruit)], None, 10.0, 0.35))],
                                   label + 2 + k, "ball resting on the low box"))
    label += 4
    dark = Material((0.07, 0.07, 0.08), specular=0.2)
    objects.append(SceneObject([Box((380.0 + rng.uniform(-30, 30), 40.0 + rng.uniform(-30, 30), 30.0),
                                    (45.0, 35.0, 30.0), dark, rng.uniform(-30, 30))], label, "dark box on dark table"))
    objects.append(SceneObject([Box((-80.0 + rng.uniform(-30, 30), 430.0, 15.0), (130.0, 95.0, 15.0),
                                    Material((0.16, 0.20, 0.18)), rng.uniform(-20, 20))], label + 1,
                               "dark binder lying flat (30 mm)"))
    yaw = rng.uniform(-60.0, 60.0)
    objects.append(SceneObject([Cylinder((0.0 + rng.uniform(-40, 40), -120.0, 8.0), 8.0, 65.0,
                                         Material((0.20, 0.35, 0.85)), yaw=yaw)], label + 2,
                               "marker (radius 8 mm)"))
    objects.append(SceneObject([Box((330.0, 330.0, 1.5), (110.0, 80.0, 1.5), Material((0.55, 0.30, 0.70)),
                                    rng.uniform(-20, 20))], label + 3, "coloured sheet (3 mm)"))
    height = 620.0 + rng.uniform(-40.0, 40.0)
    return SceneSpec("fruit_on_dark_table", "fruit_on_dark_table", seed, (rng.uniform(-50.0, 50.0), -700.0, height),
                     (0.0, 170.0 + rng.uniform(-30.0, 30.0), 0.0), objects, disparity_window=7, **_CALIBRATED_SENSORS,
                     light_direction=(-0.2 + 0.4 * rng.random(), -0.5, 1.0),
                     description="a pile of touching fruit, balls on a low box against a tall box, dark objects, "
                     "a marker and a sheet on a dark grey table whose front edge is in view",
                     exercises=["touching piles and stacked objects", "dark objects on a dark support",
                                "thin and flat objects", "table front edge"])
