"""Print tolerance of a unit from the building standard (issue 27, item 1).

DIN 18202 (Table 2, "Grenzabweichungen fuer Masse im Grundriss", plan dimensions such as
lengths, widths, axis and grid dimensions): the permissible deviation of a dimension grows with
its nominal length,

    up to 3 m: +-12 mm,  3-6 m: +-16 mm,  6-15 m: +-20 mm,  15-30 m: +-24 mm

(the bound of each row is inclusive: "bis 3 m"). A printed unit's dimension here is its
position from the site's reference point: the point the setting-out of the building starts
from. Default reference: the first gauge reflector of the survey (``survey.gauge[0]``, l1 on
the paper workshop, the world's origin there): the map frame is anchored on it (initial
trilateration, Eqs. 2-3, puts l1 at the origin and l2 on the x axis), so it is the site datum
the robot's estimate, and every wall, is measured from. A world can name another reflector or
a point (``reference: [x, y]``).

A unit's tolerance is that of its design centreline point NEAREST the reference: the smallest
of its points' tolerances, so a unit within it has every point within the standard at that
point's own distance. Beyond the table's last bound (30 m) the last row is used (the standard
goes on growing; holding the last row is the conservative side).

World section (OPTIONAL, every key optional)::

    print_tolerance:
      reference: l1            # a reflector id or [x, y] (m, world frame)
      table: [[3, 0.012], [6, 0.016], [15, 0.020], [30, 0.024]]   # [up to m, +- m] rows
      fixed_m: 0.02            # one value for every unit instead of the table
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.errors import InputError
from twin.tools.validate import Node, check_float, check_vec

#: DIN 18202 Table 2, row "plan dimensions": (nominal length up to, m; permissible deviation +- m)
DIN18202_PLAN: tuple[tuple[float, float], ...] = (
    (3.0, 0.012), (6.0, 0.016), (15.0, 0.020), (30.0, 0.024))

KEYS = ("reference", "table", "fixed_m")


@dataclass(frozen=True)
class PrintTolerance:
    """Permissible deviation by distance from the site reference. ``reference``: a reflector
    id, or an (x, y) point; ``None`` = the survey's first gauge reflector."""

    table: tuple[tuple[float, float], ...] = DIN18202_PLAN
    fixed_m: float | None = None
    reference: str | tuple[float, float] | None = None

    def at_distance_m(self, distance_m: float) -> float:
        """The permissible deviation of a dimension of ``distance_m`` (>= 0)."""
        if self.fixed_m is not None:
            return self.fixed_m
        for upto_m, tol_m in self.table:
            if distance_m <= upto_m:
                return tol_m
        return self.table[-1][1]


def reference_xy(tol: PrintTolerance, reflectors_xy: Mapping[str, tuple[float, float]],
                 gauge: tuple[str, str]) -> tuple[float, float]:
    """The site reference point (world frame, m)."""
    ref = gauge[0] if tol.reference is None else tol.reference
    if isinstance(ref, str):
        return reflectors_xy[ref]
    return ref


def unit_tolerance_m(tol: PrintTolerance, ref_xy: tuple[float, float],
                     centreline_m: NDArray[np.float64]) -> float:
    """Tolerance of a unit with design centreline points ``centreline_m`` (n, 2): that of its
    point nearest the reference (see the module doc)."""
    d = np.hypot(centreline_m[:, 0] - ref_xy[0], centreline_m[:, 1] - ref_xy[1])
    return tol.at_distance_m(float(d.min()))


def parse_print_tolerance(parent: Node, reflector_ids: Collection[str],
                          key: str = "print_tolerance") -> PrintTolerance:
    """The validated optional section (absent: the DIN table from the gauge reflector)."""
    n = parent.child(key, KEYS, {})
    ref: str | tuple[float, float] | None = None
    if n.has("reference"):
        raw = n.raw("reference")
        if isinstance(raw, str):
            if raw not in reflector_ids:
                raise n.error("reference", f"a reflector id of the world or [x, y], got {raw!r}")
            ref = raw
        else:
            x, y = check_vec(n.source, n.sub("reference"), raw, 2)
            ref = (x, y)
    fixed = n.opt_num("fixed_m", lo=0.0, hi=1.0, lo_open=True)
    if fixed is not None and n.has("table"):
        raise n.error("fixed_m", "either fixed_m or table, not both")
    table = DIN18202_PLAN
    if n.has("table"):
        rows: list[tuple[float, float]] = []
        for k, row in n.items("table"):
            expected = "a row [up to m, +- m] with increasing bounds and tolerances in (0, 1] m"
            if not isinstance(row, list) or len(row) != 2:
                raise InputError(n.source, k, expected)
            upto = check_float(n.source, k + "[0]", row[0], lo=0.0, lo_open=True, hi=1e4)
            t = check_float(n.source, k + "[1]", row[1], lo=0.0, lo_open=True, hi=1.0)
            if rows and (upto <= rows[-1][0] or t < rows[-1][1]):
                raise InputError(n.source, k, expected)
            rows.append((upto, t))
        if not rows:
            raise n.error("table", "at least one row [up to m, +- m]")
        table = tuple(rows)
    return PrintTolerance(table, fixed, ref)
