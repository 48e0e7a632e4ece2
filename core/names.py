"""Names the input gives its regions, carried to the simulation formats' groups.

A CAD drawing names materials by layer (a DXF layer, a curve's ``"name"`` in the domain JSON):
the region a named closed curve bounds takes its name, and a region inside several named curves
the name of the innermost (the smallest that holds it). The regions themselves are the faces of
the arrangement (``arrangement.py``); ``export.mesh_groups`` adds a 2-D group per name beside the
numbered ``region_<k>`` groups.
"""

from __future__ import annotations

import numpy as np
import shapely


def region_names(curves, regions) -> tuple:
    """``(r,)``: the name of each region (a shapely polygon of the arrangement), or None: that
    of the smallest named closed curve holding a point inside it."""
    named = [c for c in curves if c.closed and c.name is not None and len(c.points) >= 3]
    if not named:
        return ()
    loops = shapely.polygons([c.points for c in named])
    loops = shapely.make_valid(loops)
    area = shapely.area(loops)
    inside = shapely.point_on_surface(np.asarray(regions, dtype=object))
    at, loop = shapely.STRtree(loops).query(inside, predicate="within")
    names: list = [None] * len(regions)
    best = np.full(len(regions), np.inf)
    for r, k in zip(at.tolist(), loop.tolist()):
        if area[k] < best[r]:
            best[r], names[r] = area[k], named[k].name
    return tuple(names)
