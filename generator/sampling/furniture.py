"""Furniture and items in their own frame: tables, shelves, floor objects and small items.

Each sampler returns ``(local_parts, dims, category)``: ``local_parts`` a list of (shape, centre in the object
frame (3,), dims) with the object standing on its local z = 0, ``dims`` the object's (w, d, h) bounding
extents (m) and ``category`` the ObjectSpec category. Sizes (m, U = uniform):
    * table: top U[0.8, 1.6] x U[0.6, 1.0] at U[0.7, 0.8] high, 4 cm top, 5 cm square legs;
    * shelf: U[0.6, 1.2] wide, U[0.3, 0.45] deep, U[1.0, 1.9] high, 3 cm sides, 2-4 boards (local -y = back);
    * floor objects: cabinet, box, cylinder, sphere; small items: box, cylinder, glass, lamp, sphere.
"""

from __future__ import annotations

import numpy as np

__all__ = ["floor_item", "shelf", "small_item", "table"]


def table(rng: np.random.Generator):
    w, d, h = rng.uniform(0.8, 1.6), rng.uniform(0.6, 1.0), rng.uniform(0.7, 0.8)
    top, leg = 0.04, 0.05
    parts = [("box", (0, 0, h - top / 2), (w, d, top))]
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(("box", (sx * (w / 2 - leg), sy * (d / 2 - leg), (h - top) / 2), (leg, leg, h - top)))
    return parts, (w, d, h), "table"


def shelf(rng: np.random.Generator):
    """Shelf unit: local x = width, local -y = its back (against the wall), front towards +y."""
    w, d, h = rng.uniform(0.6, 1.2), rng.uniform(0.3, 0.45), rng.uniform(1.0, 1.9)
    side, board = 0.03, 0.03
    parts = [("box", (-w / 2 + side / 2, 0, h / 2), (side, d, h)), ("box", (w / 2 - side / 2, 0, h / 2), (side, d, h))]
    n_boards = int(rng.integers(2, 5))
    for k in range(n_boards):
        z = board / 2 + k * (h - board) / (n_boards - 1)
        parts.append(("box", (0, 0, z), (w - 2 * side, d, board)))
    return parts, (w, d, h), "shelf"


def floor_item(rng: np.random.Generator, kind: str):
    """kind: "cabinet" | "box" | "cylinder" | "sphere"."""
    if kind == "cabinet":
        w, d, h = rng.uniform(0.4, 1.2), rng.uniform(0.4, 0.6), rng.uniform(0.5, 1.0)
        return [("box", (0, 0, h / 2), (w, d, h))], (w, d, h), "cabinet"
    if kind == "box":
        w, d, h = rng.uniform(0.25, 0.6, size=3)
        return [("box", (0, 0, h / 2), (w, d, h))], (w, d, h), "box"
    if kind == "cylinder":
        r, h = rng.uniform(0.12, 0.3), rng.uniform(0.4, 0.9)
        return [("cylinder", (0, 0, h / 2), (r, h))], (2 * r, 2 * r, h), "cylinder"
    r = rng.uniform(0.1, 0.3)
    return [("sphere", (0, 0, r), (r,))], (2 * r, 2 * r, 2 * r), "sphere"


def small_item(rng: np.random.Generator, kind: str):
    """kind: "box" | "cylinder" | "glass" | "lamp" | "sphere"."""
    if kind == "box":
        w, d, h = rng.uniform(0.08, 0.3, size=3)
        return [("box", (0, 0, h / 2), (w, d, h))], (w, d, h), "box"
    if kind in ("cylinder", "glass"):
        r, h = rng.uniform(0.03, 0.1), rng.uniform(0.08, 0.35)
        return [("cylinder", (0, 0, h / 2), (r, h))], (2 * r, 2 * r, h), kind
    if kind == "lamp":
        r_base, h_stem, r_bulb = rng.uniform(0.05, 0.08), rng.uniform(0.15, 0.3), rng.uniform(0.06, 0.1)
        parts = [("cylinder", (0, 0, h_stem / 2), (r_base, h_stem)), ("sphere", (0, 0, h_stem + r_bulb), (r_bulb,))]
        return parts, (2 * r_bulb, 2 * r_bulb, h_stem + 2 * r_bulb), "lamp"
    r = rng.uniform(0.04, 0.12)
    return [("sphere", (0, 0, r), (r,))], (2 * r, 2 * r, 2 * r), "sphere"
