"""The rigid model's derivative fused for the batch: fewer numpy calls, no large temporaries.

`BatchRates(p)(Y)` is ``host.sim.rigid.core_rates`` for the (12, N) columns of
the batch (position, velocity, disc axis, angular momentum), written on
(3, N) blocks so that one numpy call serves three components, into work
arrays allocated once (views of them as the batch narrows), with the
coefficient laws of ``"hummel"`` and ``"tables"`` inlined:

- the tables (CL, CD, CM and CRr) are evaluated together by
  `host.sim.aero_tables.FusedTables` (one piece search per axis);
- the flat-plate blend outside the law's fitted range of angle of attack is
  computed only for the columns outside it (inside it the blend weight is
  exactly 1 and the blended value is the law's own, bit for bit).

Each quantity is computed with the same floating-point operations in the same
order as in ``core_rates`` (sums of three products as (a + b) + c, products
and quotients as written there; in places the operands of an addition or a
multiplication are swapped, which IEEE arithmetic gives exactly the same
result for), so the two agree to the last bit;
tests/host/test_sim_batch_fused.py checks that for both laws, with and
without the blend, in constant and log wind. The seed law and
``aero_on=False`` use ``core_rates`` itself.
"""

from __future__ import annotations

import math

import numpy as np

from host.sim.aero import ARRAY
from host.sim.aero_tables import FusedTables
from host.sim.rigid import core_rates
from host.sim.types import RigidParams

# rows of a (3, N) block rolled by one and by two: cross products as a[R1] b[R2] - a[R2] b[R1]
_R1 = np.array([1, 2, 0])
_R2 = np.array([2, 0, 1])
_N3 = 10      # work arrays of shape (3, N) and (N,) of one evaluation
_N1 = 19


def _dot3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Column-wise dot product of two (3, N) blocks, summed as (x + y) + z."""
    q = a * b
    return q[0] + q[1] + q[2]


def generic_rates(Y: np.ndarray, p: RigidParams) -> np.ndarray:
    """(12, N) derivative of the batch columns through ``core_rates`` (any law)."""
    out = core_rates(Y[2], Y[3], Y[4], Y[5], Y[6], Y[7], Y[8], Y[9], Y[10], Y[11], p, ARRAY)
    return np.stack([Y[3], Y[4], Y[5], out[0], out[1], out[2], out[3], out[4], out[5],
                     out[6], out[7], out[8]])


class BatchRates:
    """The derivative of the batch's (12, N) columns for one parameter set."""

    def __init__(self, p: RigidParams):
        self.p = p
        c = p.aero
        self.fused = p.aero_on and c.law in ("hummel", "tables")
        if not self.fused:
            return
        self.law = c.law
        self.tables = FusedTables(c.tables) if c.law == "tables" and c.tables else None
        self.izz = p.izz_kg_m2
        self.inv_ixx = 1.0 / p.ixx_kg_m2
        self.inv_m = 1.0 / p.mass_kg
        self.g = p.g_mps2
        self.d = p.diameter_m
        self.k = 0.5 * p.rho_kg_m3 * p.area_m2
        self.cnr = c.CNr * (p.rho_kg_m3 / c.rho_ref_kg_m3)
        self.wind = np.asarray(p.wind_mps, dtype=float)[:, None]
        self.log_wind = p.log_wind
        if p.log_wind:
            self.z0 = p.roughness_m
            self.zg = p.ground_z_m
            self.log_ref = math.log(p.wind_ref_height_m / p.roughness_m)
        self.lo, self.hi = c.fit_range_rad
        self.bw = c.blend_width_rad
        self.blend = not p.faithful
        self.cn90, self.cdf, self.k_cp = c.CN90, c.CDf, c.k_cp
        # rows CRr, CRp, CMq of the law (Hummel's CRr is a constant) and their flat-plate
        # values: no spin-driven roll, both dampings at their mean
        self.damping = np.array([[c.CRp], [c.CMq]])
        self.crr_damping = np.array([[c.CRr], [c.CRp], [c.CMq]])
        damp = 0.5 * (c.CRp + c.CMq)
        self.plate_rest = np.array([[0.0], [damp], [damp]])
        # Hummel's law: spin_roll is -CRr sqrt(d/g) r
        self.sqrt_dg = math.sqrt(p.diameter_m / p.g_mps2)
        self._cap = 0
        self._width = -1

    def __call__(self, Y: np.ndarray) -> np.ndarray:
        """The (12, N) derivative of the columns Y."""
        out = np.empty(Y.shape)
        self.into(Y, out)
        return out

    def _work(self, width: int):
        """Work arrays of this width: views of arrays allocated for the widest call so
        far (the batch only narrows), so that no evaluation allocates large temporaries."""
        if width != self._width:
            if width > self._cap:
                self._cap = width
                self._v3 = np.empty((_N3, 3, width))
                self._v1 = np.empty((_N1, width))
                self._v6 = np.empty((6, width))
                if self.tables is not None:
                    self.tables.reserve(width)
            self._views = ([v[:, :width] for v in self._v3], [v[:width] for v in self._v1],
                           self._v6[:, :width])
            self._width = width
        return self._views

    def into(self, Y: np.ndarray, out: np.ndarray) -> None:
        """The derivative of the columns Y, written into out (same shape, not Y)."""
        if not self.fused:
            out[...] = generic_rates(Y, self.p)
            return
        v3, v1, B = self._work(Y.shape[1])
        n, wt, na, nb, u, upv, xv, yv, a3, b3 = v3
        (nn, hn, r, V2, V, un, up, alpha, up_s, fd, fl, cc, pr, qr, kd,
         t1, t2, t3, t4) = v1
        mul, add, sub, div, take = np.multiply, np.add, np.subtract, np.divide, np.take
        out[0:3] = Y[3:6]
        n0 = Y[6:9]
        H = Y[9:12]
        mul(n0, n0, a3)                                   # n = n0 / |n0|
        add(a3[0], a3[1], nn)
        nn += a3[2]
        np.sqrt(nn, nn)
        div(n0, nn, n)
        mul(H, n, a3)                                     # hn = H.n, r = hn / Izz
        add(a3[0], a3[1], hn)
        hn += a3[2]
        div(hn, self.izz, r)
        mul(hn, n, a3)                                    # wt = (H - hn n) / Ixx
        sub(H, a3, wt)
        wt *= self.inv_ixx
        take(n, _R1, axis=0, out=na, mode="clip")
        take(n, _R2, axis=0, out=nb, mode="clip")
        take(wt, _R1, axis=0, out=a3, mode="clip")        # n' = wt x n
        a3 *= nb
        take(wt, _R2, axis=0, out=b3, mode="clip")
        b3 *= na
        sub(a3, b3, out[6:9])
        if self.log_wind:                                 # u = v - wind(z)
            h = np.maximum(Y[2] - self.zg, self.z0)
            f = np.log(h / self.z0) / self.log_ref
            mul(self.wind, f, a3)
            sub(Y[3:6], a3, u)
        else:
            sub(Y[3:6], self.wind, u)
        mul(u, u, a3)                                     # V2, V, un = u.n
        add(a3[0], a3[1], V2)
        V2 += a3[2]
        np.sqrt(V2, V)
        mul(u, n, a3)
        add(a3[0], a3[1], un)
        un += a3[2]
        mul(n, un, a3)                                    # in-plane air velocity, alpha
        sub(u, a3, upv)
        mul(upv, upv, a3)
        add(a3[0], a3[1], up)
        up += a3[2]
        np.sqrt(up, up)
        np.negative(un, t1)
        np.arctan2(t1, up, alpha)
        self._coefficients(alpha, r, V, B, t1, t2)
        k = self.k
        np.maximum(up, 1e-12, out=up_s)
        mul(B[1], -k, fd)                                 # fd = -k CD V
        fd *= V
        mul(B[0], k, fl)                                  # fl = k CL V2 V / up
        fl *= V2
        fl *= V
        fl /= up_s
        np.maximum(V2, 1e-24, out=cc)
        div(un, cc, cc)
        acc = out[3:6]                                    # (fd u + fl (n - cc u)) / m - g
        mul(u, cc, a3)
        sub(n, a3, a3)
        a3 *= fl
        mul(u, fd, b3)
        add(b3, a3, acc)
        acc *= self.inv_m
        acc[2] -= self.g
        div(upv, up_s, xv)                                # flight frame x, y = n x x
        take(xv, _R2, axis=0, out=a3, mode="clip")
        a3 *= na
        take(xv, _R1, axis=0, out=b3, mode="clip")
        b3 *= nb
        sub(a3, b3, yv)
        mul(wt, xv, a3)                                   # roll and pitch rates
        add(a3[0], a3[1], pr)
        pr += a3[2]
        mul(wt, yv, a3)
        add(a3[0], a3[1], qr)
        qr += a3[2]
        mul(V2, k, kd)
        kd *= self.d
        if self.law == "tables":                          # spin_roll
            np.sign(r, t1)
            np.negative(t1, t1)
            t1 *= B[3]
        else:
            np.negative(B[3], t1)
            t1 *= self.sqrt_dg
            t1 *= r
        mul(B[4], pr, t2)                                 # m_roll = kd (spin + CRp p)
        t2 += t1
        t2 *= kd
        mul(B[5], qr, t3)                                 # m_pitch = kd (-CM + CMq q)
        sub(t3, B[2], t3)
        t3 *= kd
        mul(r, self.cnr, t4)                              # m_spin
        M = out[9:12]
        mul(xv, t2, a3)
        mul(yv, t3, b3)
        add(a3, b3, M)
        mul(n, t4, a3)
        M += a3

    def _coefficients(self, alpha: np.ndarray, r: np.ndarray, V: np.ndarray, B: np.ndarray,
                      t1: np.ndarray, t2: np.ndarray) -> None:
        """Rows CL, CD, CM, CRr, CRp, CMq of B as host.sim.aero.coefficients gives them
        (t1, t2: scratch of alpha's shape)."""
        c = self.p.aero
        if self.tables is not None:
            np.abs(r, t1)                                 # advance ratio d |r| / (2 V)
            t1 *= self.d
            np.maximum(V, 1e-12, out=t2)
            t2 *= 2.0
            t1 /= t2
            self.tables.evaluate_into(alpha, t1, B)
            B[4:6] = self.damping
        else:
            np.subtract(alpha, c.alpha0_rad, t1)
            np.multiply(alpha, c.CLa, B[0])
            B[0] += c.CL0
            np.multiply(t1, c.CDa, B[1])
            B[1] *= t1
            B[1] += c.CD0
            np.multiply(alpha, c.CMa, B[2])
            B[2] += c.CM0
            B[3:6] = self.crr_damping
        if self.blend:
            j = ((alpha < self.lo) | (alpha > self.hi)).nonzero()[0]
            if j.size:
                self._blend(B, alpha[j], j)

    def _blend(self, B: np.ndarray, a: np.ndarray, j: np.ndarray) -> None:
        """The flat-plate blend (host.sim.aero.coefficients) of the columns j (angles a)
        outside the fitted range, where the weight is below 1. Outside the range only
        one of fit_weight's two smoothsteps is below 1 (the other is exactly 1), so
        the weight is the smoothstep of the smaller argument, bit for bit."""
        lo, hi, bw = self.lo, self.hi, self.bw
        s = np.minimum((a - (lo - bw)) / bw, ((hi + bw) - a) / bw)
        s = np.minimum(np.maximum(s, 0.0), 1.0)
        w = s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
        v = 1.0 - w
        F = np.empty((6, a.size))
        F[3:6] = self.plate_rest
        # flat plate (host.sim.aero.flat_plate): CN = CN90 sin a; CL, CD, CM
        sa = np.sin(a)
        co = np.cos(a)
        cn = self.cn90 * sa
        np.multiply(cn, co, out=F[0])
        np.add(self.cdf * co * co, cn * sa, out=F[1])
        np.multiply(self.k_cp * cn, co, out=F[2])
        B[:, j] = w * B[:, j] + v * F
