"""Point clouds as PLY files (MeshLab, CloudCompare, Open3D, PCL read them).

Written by hand: the format is a short text header plus a table of vertices, and none of
the kit's dependencies writes PLY (Open3D or plyfile would be a new dependency for ten
lines of numpy).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

#: (PLY property, numpy dtype) of each vertex column the kit writes.
PLY_PROPERTIES = (("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1"),
                  ("label", "<i4"))
_PLY_TYPES = {"<f4": "float", "u1": "uchar", "<i4": "int"}


def write_ply(path, clouds, binary: bool = True, comment: str | None = None) -> Path:
    """Write object clouds into one PLY file: x, y, z (metres, camera frame), colour, label.

    Parameters
    ----------
    path : str or Path
        The ``.ply`` file to write (parent folders are created).
    clouds : list of ObjectCloud
        From :func:`~zisvfm_lite.robot.object_clouds`; each point carries its object's
        ``label`` (an extra ``int`` vertex property that viewers show as a scalar field).
        Points without colours are written grey (128).
    binary : bool
        ``binary_little_endian`` (compact, default) or ``ascii`` (readable).
    comment : str, optional
        A header comment line (e.g. where the masks came from).

    Returns
    -------
    Path
        The file written.
    """
    path = Path(path)
    if path.suffix.lower() != ".ply":
        raise ValueError(f"path: expected a file name ending in .ply, got {path.name!r}")
    clouds = list(clouds)
    table = np.zeros(sum(c.n_points for c in clouds), dtype=list(PLY_PROPERTIES))
    start = 0
    for c in clouds:
        rows = slice(start, start + c.n_points)
        for k, axis in enumerate("xyz"):
            table[axis][rows] = c.points[:, k]
        colors = np.full((c.n_points, 3), 128, np.uint8) if c.colors is None else np.asarray(c.colors, np.uint8)
        for k, channel in enumerate(("red", "green", "blue")):
            table[channel][rows] = colors[:, k]
        table["label"][rows] = c.label
        start += c.n_points
    header = ["ply", f"format {'binary_little_endian' if binary else 'ascii'} 1.0",
              "comment zisvfm-lite object point clouds: metres, camera frame (x right, y down, z forward)"]
    if comment:
        header.append("comment " + " ".join(str(comment).split()))
    header.append(f"element vertex {len(table)}")
    header += [f"property {_PLY_TYPES[dtype]} {name}" for name, dtype in PLY_PROPERTIES]
    header.append("end_header")
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as handle:
        handle.write(("\n".join(header) + "\n").encode("ascii"))
        if binary:
            handle.write(table.tobytes())
        elif len(table):
            columns = np.column_stack([table[name].astype(np.float64) for name, _ in PLY_PROPERTIES])
            np.savetxt(handle, columns, fmt=["%.9g"] * 3 + ["%d"] * 4)
    return path
