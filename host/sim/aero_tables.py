"""Measured coefficient tables of the ``"tables"`` aerodynamic law (wind-tunnel data).

A disc file with ``"law": "tables"`` (``host/sim/discs/ultrastar-potts-crowther.json``)
gives CL, CD and CM against the angle of attack and the spin-induced roll moment CRr
against angle of attack and advance ratio d |r| / (2 V). They are interpolated as
Hummel (2003) interpolated the same Potts & Crowther (2002) data in MATLAB:

- CL, CD, CM: the cubic interpolating spline with not-a-knot end conditions
  (MATLAB ``interp1(..., 'spline')``);
- CRr: the tensor product of such splines in advance ratio and alpha (MATLAB
  ``interp2(..., 'spline')``).

Outside a table the end value is held (no polynomial extrapolation). The splines are
written here from their definition (continuity of value, slope and curvature at the
inner knots, continuity of the third derivative at the second and the last but one
knot); the tests compare them with scipy's ``CubicSpline`` and
``RectBivariateSpline``. Every piece is stored as polynomial coefficients in the
offset from its left knot, so one evaluation is a bisection and a Horner scheme, on
Python floats (the single-flight integrator) or numpy arrays (the batch).
"""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import dataclass, field

import numpy as np


def not_a_knot_coefficients(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(n - 1, 4) coefficients c[k, p] of the not-a-knot cubic spline through (x, y):
    on [x_k, x_k+1] the spline is sum_p c[k, p] (t - x_k)^p.

    ``y`` may be (n,) or (n, m) (m splines on the same knots; then (n - 1, 4, m)).
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n = x.size
    if n < 4 or np.any(np.diff(x) <= 0):
        raise ValueError("a spline table needs at least four strictly increasing points")
    flat = y.reshape(n, -1)
    h = np.diff(x)
    # unknowns: second derivatives M_0..M_{n-1}
    A = np.zeros((n, n))
    rhs = np.zeros((n, flat.shape[1]))
    slope = np.diff(flat, axis=0) / h[:, None]
    for i in range(1, n - 1):
        A[i, i - 1] = h[i - 1]
        A[i, i] = 2.0 * (h[i - 1] + h[i])
        A[i, i + 1] = h[i]
        rhs[i] = 6.0 * (slope[i] - slope[i - 1])
    # not-a-knot: the third derivative (M_{k+1} - M_k) / h_k is continuous at x_1 and x_{n-2}
    A[0, 0], A[0, 1], A[0, 2] = h[1], -(h[0] + h[1]), h[0]
    A[-1, -3], A[-1, -2], A[-1, -1] = h[-1], -(h[-2] + h[-1]), h[-2]
    M = np.linalg.solve(A, rhs)
    hh = h[:, None]
    c0 = flat[:-1]
    c1 = slope - hh * (2.0 * M[:-1] + M[1:]) / 6.0
    c2 = M[:-1] / 2.0
    c3 = (M[1:] - M[:-1]) / (6.0 * hh)
    coef = np.stack([c0, c1, c2, c3], axis=1)
    return coef.reshape((n - 1, 4, *y.shape[1:]))


def _cell(knots: tuple[float, ...], x: float) -> tuple[int, float]:
    """Index of the piece holding x (clamped to the table) and the offset in it."""
    if x <= knots[0]:
        return 0, 0.0
    last = len(knots) - 2
    if x >= knots[-1]:
        return last, knots[-1] - knots[last]
    k = bisect.bisect_right(knots, x) - 1
    return k, x - knots[k]


def _cells(knots: np.ndarray, x) -> tuple[np.ndarray, np.ndarray]:
    xc = np.minimum(np.maximum(x, knots[0]), knots[-1])
    k = np.minimum(np.searchsorted(knots, xc, side="right") - 1, knots.size - 2)
    return k, xc - knots[k]


@dataclass(frozen=True)
class Spline1D:
    """A not-a-knot cubic spline through tabulated points, end values held outside."""

    knots: tuple[float, ...]
    values: tuple[float, ...]
    _coef: tuple = field(init=False, repr=False, compare=False)
    _knots_np: np.ndarray = field(init=False, repr=False, compare=False)
    _coef_np: np.ndarray = field(init=False, repr=False, compare=False)
    _columns: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if len(self.knots) != len(self.values):
            raise ValueError(f"a table needs as many values as angles "
                             f"({len(self.values)} values, {len(self.knots)} angles)")
        c = not_a_knot_coefficients(np.array(self.knots), np.array(self.values))
        object.__setattr__(self, "_coef", tuple(tuple(float(v) for v in row) for row in c))
        object.__setattr__(self, "_knots_np", np.array(self.knots, dtype=float))
        object.__setattr__(self, "_coef_np", c)
        object.__setattr__(self, "_columns", tuple(c[:, p].copy() for p in range(4)))

    def cells(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Piece indices and offsets of the array x (for `at`; shared by splines on
        the same knots)."""
        return _cells(self._knots_np, x)

    def at(self, k: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Values at the pieces and offsets `cells` gave (same knots)."""
        c0, c1, c2, c3 = self._columns
        return c0[k] + t * (c1[k] + t * (c2[k] + t * c3[k]))

    def __call__(self, x):
        """Value at x (a float, or a numpy array)."""
        if isinstance(x, np.ndarray):
            k, t = _cells(self._knots_np, x)
            c0, c1, c2, c3 = self._columns
            return c0[k] + t * (c1[k] + t * (c2[k] + t * c3[k]))
        k, t = _cell(self.knots, x)
        c0, c1, c2, c3 = self._coef[k]
        return c0 + t * (c1 + t * (c2 + t * c3))


@dataclass(frozen=True)
class Spline2D:
    """Tensor-product not-a-knot bicubic spline on a grid (rows: x, columns: y),
    end values held outside the grid."""

    x: tuple[float, ...]
    y: tuple[float, ...]
    values: tuple[tuple[float, ...], ...]     # values[i][j] at (x[i], y[j])
    _patch: np.ndarray = field(init=False, repr=False, compare=False)
    _patch_list: tuple = field(init=False, repr=False, compare=False)
    _x_np: np.ndarray = field(init=False, repr=False, compare=False)
    _y_np: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        v = np.array(self.values, dtype=float)
        if v.shape != (len(self.x), len(self.y)):
            raise ValueError(f"a table of {len(self.x)} x {len(self.y)} values was expected, "
                             f"got {v.shape[0]} x {v.shape[1] if v.ndim == 2 else '?'}")
        # cardinal splines: the coefficients of the spline through each unit vector
        bx = not_a_knot_coefficients(np.array(self.x), np.eye(len(self.x)))   # (kx, 4, nx)
        by = not_a_knot_coefficients(np.array(self.y), np.eye(len(self.y)))   # (ky, 4, ny)
        patch = np.einsum("kpa,ab,iqb->kipq", bx, v, by)
        object.__setattr__(self, "_patch", patch)
        object.__setattr__(self, "_patch_list", tuple(
            tuple(tuple(float(c) for c in patch[k, i].ravel()) for i in range(patch.shape[1]))
            for k in range(patch.shape[0])))
        object.__setattr__(self, "_x_np", np.array(self.x, dtype=float))
        object.__setattr__(self, "_y_np", np.array(self.y, dtype=float))

    def __call__(self, x, y):
        """Value at (x, y): floats, or numpy arrays of one shape."""
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
            k, s = _cells(self._x_np, x)
            i, t = _cells(self._y_np, y)
            c = self._patch[k, i]                       # (..., 4, 4)
            rows = c[..., 0] + t[..., None] * (c[..., 1] + t[..., None] * (
                c[..., 2] + t[..., None] * c[..., 3]))  # (..., 4) in powers of s
            return rows[..., 0] + s * (rows[..., 1] + s * (rows[..., 2] + s * rows[..., 3]))
        k, s = _cell(self.x, x)
        i, t = _cell(self.y, y)
        c = self._patch_list[k][i]
        r0 = c[0] + t * (c[1] + t * (c[2] + t * c[3]))
        r1 = c[4] + t * (c[5] + t * (c[6] + t * c[7]))
        r2 = c[8] + t * (c[9] + t * (c[10] + t * c[11]))
        r3 = c[12] + t * (c[13] + t * (c[14] + t * c[15]))
        return r0 + s * (r1 + s * (r2 + s * r3))


@dataclass(frozen=True)
class AeroTables:
    """The tables of a ``"tables"`` disc, angles in radians."""

    cl: Spline1D
    cd: Spline1D
    cm: Spline1D
    crr: Spline2D            # rows: advance ratio, columns: alpha (rad)

    def cl_cd_cm(self, alpha):
        """(CL, CD, CM) at alpha; arrays share the piece search where the knots agree."""
        if not isinstance(alpha, np.ndarray):
            return self.cl(alpha), self.cd(alpha), self.cm(alpha)
        k, t = self.cl.cells(alpha)
        cl = self.cl.at(k, t)
        cd = self.cd.at(k, t) if self.cd.knots == self.cl.knots else self.cd(alpha)
        cm = self.cm.at(k, t) if self.cm.knots == self.cl.knots else self.cm(alpha)
        return cl, cd, cm

    @classmethod
    def from_json(cls, aero: dict) -> AeroTables:
        """Build from a disc file's ``aero`` section (alpha in degrees there)."""
        def one(name: str) -> Spline1D:
            tab = _table(aero, name)
            a = tuple(math.radians(float(v)) for v in tab["alpha_deg"])
            return Spline1D(a, tuple(float(v) for v in tab["values"]))

        tab = _table(aero, "CRr")
        if "advance_ratio" not in tab:
            raise ValueError("table CRr needs advance_ratio")
        crr = Spline2D(tuple(float(v) for v in tab["advance_ratio"]),
                       tuple(math.radians(float(v)) for v in tab["alpha_deg"]),
                       tuple(tuple(float(v) for v in row) for row in tab["values"]))
        return cls(one("CL"), one("CD"), one("CM"), crr)


def _table(aero: dict, name: str) -> dict:
    tab = aero.get(name)
    if not isinstance(tab, dict) or "alpha_deg" not in tab or "values" not in tab:
        raise ValueError(f"aero.{name} must be an object with alpha_deg and values")
    a = [float(v) for v in tab["alpha_deg"]]
    if any(not math.isfinite(v) for v in a) or any(b <= c for c, b in itertools.pairwise(a)):
        raise ValueError(f"aero.{name}.alpha_deg must be finite and strictly increasing")
    return tab


# ----------------------------------------------------------------------------
# The batch's fused evaluation: every table at once, one piece search per axis


def _piece_map(knots: np.ndarray, union: np.ndarray) -> np.ndarray:
    """For idx = searchsorted(union, x, "right") (0..len(union)), the piece of the
    table on ``knots`` that holds x once x is clamped to the table (``_cells``'
    piece): the union refines the table's knots, so the piece holding the union
    piece's left end holds all of it."""
    n_u = union.size
    left = union[np.clip(np.arange(n_u + 1) - 1, 0, n_u - 2)]
    xc = np.minimum(np.maximum(left, knots[0]), knots[-1])
    return np.minimum(np.searchsorted(knots, xc, side="right") - 1, knots.size - 2)


class FusedTables:
    """CL, CD, CM and CRr of an `AeroTables` evaluated together on arrays (the batch).

    One `searchsorted` over the union of every table's alpha knots gives each
    table's piece, one over the advance-ratio knots gives CRr's row; the
    polynomial pieces are gathered with one `take` per group and summed with the
    same Horner schemes (same coefficients, same offsets from the same knots) as
    `Spline1D.at` and `Spline2D.__call__`, so the values are bitwise those of
    `AeroTables.cl_cd_cm` and `AeroTables.crr`.
    """

    def __init__(self, tables: AeroTables):
        ones = (tables.cl, tables.cd, tables.cm)
        crr = tables.crr
        knots = [s._knots_np for s in ones] + [crr._y_np]
        union = np.unique(np.concatenate(knots))
        self.union = union
        self.u_lo, self.u_hi = float(union[0]), float(union[-1])
        # 1D tables: rows p * 3 + s hold coefficient p of table s for each union index
        pieces = [_piece_map(s._knots_np, union) for s in ones]
        self.coef1 = np.ascontiguousarray(np.stack(
            [s._coef_np[k, p] for p in range(4) for s, k in zip(ones, pieces, strict=True)]))
        self.left1 = np.stack([s._knots_np[k] for s, k in zip(ones, pieces, strict=True)])
        lo = np.array([[s.knots[0]] for s in ones])
        hi = np.array([[s.knots[-1]] for s in ones])
        self.clamp1 = None if (np.all(lo == self.u_lo) and np.all(hi == self.u_hi)) else (lo, hi)
        # CRr: rows advance ratio (own search), columns alpha (the union's)
        x_np, y_np = crr._x_np, crr._y_np
        self.ax_knots = x_np
        self.ax_lo, self.ax_hi = float(x_np[0]), float(x_np[-1])
        ka = _piece_map(x_np, x_np)                       # idx over its own knots
        self.ax_left = x_np[ka]
        ny = y_np.size - 1                                 # alpha pieces of the patch grid
        self.ax_row = ka * ny
        ia = _piece_map(y_np, union)
        self.al_piece = ia
        self.al_left = y_np[ia]
        self.al_lo, self.al_hi = float(y_np[0]), float(y_np[-1])
        patch = crr._patch                                # (kx, ky, 4 (s), 4 (t))
        # rows q * 4 + p: coefficient of s^p t^q, columns: the flat patch index
        self.patch = np.ascontiguousarray(
            patch.transpose(3, 2, 0, 1).reshape(16, -1))
        self._cap = 0                                     # width of the gather arrays
        self._g1 = self._g2 = np.empty((0, 0))

    def reserve(self, width: int) -> None:
        """Allocate the gather arrays for evaluations of up to ``width`` points."""
        self._g1 = np.empty((12, width))
        self._g2 = np.empty((16, width))
        self._cap = width

    def evaluate(self, alpha: np.ndarray, adv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """((3, n) array of CL, CD, CM, (n,) CRr) at angles alpha and advance ratios adv."""
        out = np.empty((4, alpha.size))
        self.evaluate_into(alpha, adv, out)
        return out[0:3], out[3]

    def evaluate_into(self, alpha: np.ndarray, adv: np.ndarray, out: np.ndarray) -> None:
        """CL, CD, CM, CRr at alpha and adv (arrays of one length n) into rows 0-3 of out."""
        n = alpha.size
        if self._cap < n:
            self.reserve(n)
        xc = np.minimum(np.maximum(alpha, self.u_lo), self.u_hi)
        idx = np.searchsorted(self.union, xc, side="right")
        c = self.coef1.take(idx, axis=1, out=self._g1[:, :n], mode="clip")       # (12, n)
        if self.clamp1 is None:
            t = xc - self.left1.take(idx, axis=1)
        else:
            lo, hi = self.clamp1
            t = np.minimum(np.maximum(xc, lo), hi) - self.left1.take(idx, axis=1)
        np.add(c[0:3], t * (c[3:6] + t * (c[6:9] + t * c[9:12])), out[0:3])
        # CRr
        ac = np.minimum(np.maximum(adv, self.ax_lo), self.ax_hi)
        ja = np.searchsorted(self.ax_knots, ac, side="right")
        s = ac - self.ax_left.take(ja)
        yc = np.minimum(np.maximum(xc, self.al_lo), self.al_hi)
        tt = yc - self.al_left.take(idx)
        cc = self.patch.take(self.ax_row.take(ja) + self.al_piece.take(idx), axis=1,
                             out=self._g2[:, :n], mode="clip")                    # (16, n)
        rows = cc[0:4] + tt * (cc[4:8] + tt * (cc[8:12] + tt * cc[12:16]))         # (4, n) in s
        np.add(rows[0], s * (rows[1] + s * (rows[2] + s * rows[3])), out[3])
