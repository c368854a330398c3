"""Stress recipes: the cases real tabletop frames show and the bundled scenes lack.

They are the *tuning* set of the weight-free stand-ins (``zisvfm_lite.standins``): every
parameter of the stand-ins is chosen on these seeds, never on a real frame, and then
checked on real frames. One recipe, ``household_clutter``, draws from the seed:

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

Not bundled: render with ``generate_scene("household_clutter", seed)``.
"""
from __future__ import annotations

from .numerics import _cos_sin_deg, _Rand
from .primitives import Box, Cylinder, Ellipsoid, Material, Plane, SceneObject, SceneSpec, Sphere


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

    def reserve(self, x: float, y: float, r: float) -> None:
        self.placed.append((x, y, r))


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
        mat = Material(colours[k % len(colours)], texture="noise", scale=12.0, amount=0.3,
                       seed=rng.integer(0, 1 << 30), specular=0.25)
        objects.append(SceneObject([Sphere((x, y, r), r, mat)], first_label + k, "ball touching its neighbour"))
    return objects


def _thin_things(rng: _Rand, placer: _Placer, mats, first_label: int) -> list[SceneObject]:
    out = []
    spot = placer.place(75.0)
    if spot is not None:
        c, s = _cos_sin_deg(rng.uniform(-90.0, 90.0))
        out.append(SceneObject([Cylinder((*spot, 5.0), 5.0, 70.0, Material((0.85, 0.85, 0.88), specular=0.3),
                                         axis=(c, s, 0.0))], first_label, "pen (radius 5 mm)"))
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
    """A cluttered household table with a far wall (see the module docstring)."""
    from .recipes import _Materials, _table, _wood  # recipes imports this module: import lazily

    rng = _Rand(seed)
    mats = _Materials(rng)
    floor = Plane((0.0, 0.0, -760.0), (0.0, 0.0, 1.0),
                  Material((0.50, 0.50, 0.54), (0.40, 0.40, 0.44), "noise", 40.0, seed=rng.integer(0, 1 << 30)))
    wall = Plane((0.0, 9000.0 + rng.uniform(-300.0, 300.0), 0.0), (0.0, -1.0, 0.0),
                 Material((0.86, 0.86, 0.84), (0.80, 0.80, 0.78), "noise", 300.0, amount=0.5,
                          seed=rng.integer(0, 1 << 30)))
    table = _table(rng, center=(0.0, 150.0), half=(700.0, 420.0))
    if rng.random() < 0.5:
        table.primitives[0].material = Material((0.90, 0.86, 0.78), (0.84, 0.80, 0.72), "noise", 50.0, amount=0.4,
                                                seed=rng.integer(0, 1 << 30))
    else:
        table.primitives[0].material = _wood(rng.integer(0, 1 << 30))
    objects = [SceneObject([floor], 0, "floor"), SceneObject([wall], 0, "wall at ~9 m"), table]
    placer = _Placer(rng)
    label = 1
    fruit = [(0.95, 0.55, 0.10), (0.85, 0.15, 0.12), (0.95, 0.85, 0.20), (0.45, 0.70, 0.20), (0.60, 0.20, 0.25)]
    row = _fruit_row(rng, placer, fruit, label)
    objects += row
    label += len(row)
    spot = placer.place(80.0)
    if spot is not None:
        half = (rng.uniform(45.0, 65.0), rng.uniform(35.0, 50.0), rng.uniform(30.0, 50.0))
        objects.append(SceneObject([Box((*spot, half[2]), half, mats.object(), rng.uniform(-30, 30))], label,
                                   "box with a ball on top"))
        r = rng.uniform(18.0, 26.0)
        objects.append(SceneObject([Sphere((spot[0] + rng.uniform(-10, 10), spot[1] + rng.uniform(-8, 8),
                                            2.0 * half[2] + r), r, mats.object())], label + 1, "ball on the box"))
        label += 2
    thin = _thin_things(rng, placer, mats, label)
    objects += thin
    label += 3
    spot = placer.place(70.0)
    if spot is not None:
        objects.append(SceneObject([Box((*spot, 35.0), (55.0, 40.0, 35.0), Material((0.08, 0.08, 0.09), specular=0.2),
                                        rng.uniform(-40, 40))], label, "dark box (albedo 0.08)"))
    label += 1
    spot = placer.place(95.0)
    if spot is not None:
        bag = Material((0.22, 0.24, 0.32), (0.35, 0.38, 0.50), "noise", 30.0, amount=0.6, seed=rng.integer(0, 1 << 30),
                       specular=0.8, reflective_holes=True)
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
                     (0.0, target_y, 0.0), objects, sensor="structured_light", max_range_mm=10000.0,
                     light_direction=(-0.2 + 0.4 * rng.random(), -0.5, 1.0),
                     description="household clutter on a table, far floor and a wall at ~9 m: touching balls, a "
                     "ball on a box, a pen, a book, a card, a dark box, a shiny bag, a tall box",
                     exercises=["touching and stacked objects", "thin and flat objects", "far wall at ~9 m",
                                "missing depth at edges", "dark and reflective surfaces"])

