"""One model of a flight's measured signals, shared by the spin estimators.

For a signed spin ``s`` (rad/s, about the disc's +z) and an inertia ratio
``r = I3/I1``, the disc-frame signals hold these lines (signed frequencies,
positive counter-clockwise):

=================  ===========================  =====================================
signal             line                         frequency
=================  ===========================  =====================================
ax + i ay          air (aerodynamic force)      ``-s``
ax + i ay          wobble (sensor off the       ``(r - 1) s``
                   disc plane, lift tilted)
ax + i ay          wobble harmonic (in-plane    ``2 (r - 1) s``
                   offset, centripetal)
wx + i wy          free nutation                ``(r - 1) s``
wx + i wy          forced precession            ``-s``
                   (aerodynamic moment)
wx + i wy          sensor tilt / cross axis     ``0`` (``w3 sin(tilt)``)
mx + i my          the Earth's field            ``-s`` (times the nutation factor)
                   (its part across the
                   angular momentum L)
mx + i my          the field's part along L,    ``(r - 1) s``
                   tilted by the nutation
gz                 the spin itself              a rate, not a line
=================  ===========================  =====================================

Each estimator reads one or two of these lines and by itself may not know
which: the accelerometer's strongest line is the air line at ``-s`` or the
wobble line at ``(r - 1) s`` (opposite signs), the gyro phase follows the
nutation or the precession line, the magnetometer's phase the field line or
(where the field lies near the disc's axis) its nutation line.
:class:`SignalModel` holds what the flight says about the lines and their
constraints — gz's measurement or, clipped, its
sign and lower bound, I3/I1 (the prior, or measured where the nutation line is
seen beside a spin measured otherwise), the gyro's tilt offset — and
:meth:`SignalModel.assign` chooses every estimator's reading **jointly**: each
combination of readings is scored by its fits' own chi2 differences plus the
chi2 of the implied spins against each other and against the constraints, so
a reading is kept because the whole set of lines agrees, not one estimator's
peak alone. The combination (``host.flight.spin.combine``) takes the sign and
the bound from the model.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, replace

import numpy as np

#: a joint reading decides the sign when the best assignment of the other sign is
#: worse by this chi2 (alone, an estimator needs 25: it sees one signal)
JOINT_DECISIVE_CHI2 = 9.0
#: relative sigma of a spin read from the precession line (spin_methods.SYSTEMATIC_REL's)
PRECESSION_REL = 0.01
#: rms rate (rad/s) at which the air-velocity direction turns in the disc plane over a
#: flight: the accelerometer's air line and the gyro's precession line follow that
#: direction, not the world, so the spin they give is off by it. 0.54 rad/s rms on the
#: synthetic truth (spin relative to the air minus the spin, 180 flights of
#: bench_accuracy --quick --wide --seeds 3), 0.58 for the accelerometer against gz on
#: the five flatball throws with a right clock; independent of the spin (0.43-0.66
#: median at 25, 50 and 75 rad/s)
FRAME_TURN_RAD_S = 0.6
#: largest chi2 one reading adds to an assignment's disagreement
AGREEMENT_CAP_CHI2 = 25.0


@dataclass(frozen=True)
class Reading:
    """One way an estimator's line can be read: the spin it implies and the fit's own cost."""

    method: str
    label: str                     # e.g. "air", "wobble", "nutation", "precession", "direct"
    spin_rad_s: float
    sigma_rad_s: float
    cost_chi2: float = 0.0         # the fit's own chi2 penalty of this reading against its best


@dataclass(frozen=True)
class SignalModel:
    """What one flight's signals say about their lines (see the module's table)."""

    inertia_ratio: float                       # I3/I1 the lines are placed with
    inertia_ratio_sigma: float
    inertia_ratio_source: str = "prior"        # prior | measured
    sign: float = 0.0                          # +1 / -1 when a clipped gz fixes it
    min_abs_spin_rad_s: float = 0.0            # |spin| lower bound from a clipped gz
    constraint: str = ""                       # the clipped gz's words
    gz_rad_s: float = float("nan")             # gz's measurement when valid
    gz_sigma_rad_s: float = float("nan")
    gyro_offset_rad_s: complex = 0j            # constant transverse rate (sensor tilt)
    spin_rad_s: float = float("nan")           # the reference spin of the chosen assignment
    spin_sigma_rad_s: float = float("nan")
    readings: dict = field(default_factory=dict, compare=False)  # method -> chosen label
    decisive: bool = False                     # the chosen assignment's sign is decided

    @property
    def nutation_k(self) -> float:
        return self.inertia_ratio - 1.0

    def lines(self, spin_rad_s: float | None = None) -> dict[str, float]:
        """Every line's signed frequency (rad/s) at ``spin_rad_s`` (default: the reference)."""
        s = self.spin_rad_s if spin_rad_s is None else float(spin_rad_s)
        k = self.nutation_k
        return {"accel air": -s, "accel wobble": k * s, "accel harmonic": 2.0 * k * s,
                "gyro nutation": k * s, "gyro precession": -s, "gyro tilt": 0.0,
                "mag field": -s, "mag nutation": k * s}

    def spin_of(self, line: str, freq_rad_s: float) -> float:
        """The spin a line seen at ``freq_rad_s`` implies."""
        k = self.nutation_k
        per_spin = {"accel air": -1.0, "accel wobble": k, "accel harmonic": 2.0 * k,
                    "gyro nutation": k, "gyro precession": -1.0, "mag field": -1.0,
                    "mag nutation": k}[line]
        return freq_rad_s / per_spin

    def allows(self, spin_rad_s: float, sigma_rad_s: float, k_sigma: float) -> bool:
        """Whether a spin respects gz's sign and lower bound (within ``k_sigma``)."""
        if self.sign and spin_rad_s * self.sign < 0:
            return False
        return not (self.min_abs_spin_rad_s
                    and abs(spin_rad_s) < self.min_abs_spin_rad_s - k_sigma * sigma_rad_s)

    def assign(self, options: dict, k_sigma: float = 3.0) -> tuple[SignalModel, dict]:
        """Choose one reading per estimator jointly; (updated model, method -> Reading).

        ``options``: method -> list of :class:`Reading` (one for an estimator
        that knows its line, two for an ambiguous one). Every combination that
        respects gz's sign and bound is scored by the readings' own costs plus
        the chi2 of their spins (and gz's, when valid) about their weighted
        mean; the best is taken. The assignment is decisive when gz gives the
        sign or the best combination of the other sign costs at least
        ``JOINT_DECISIVE_CHI2`` more.
        """
        # readings that break gz's sign or bound are out (a valid gz's sign too: it measures
        # the rate directly, two readings of other lines that happen to agree must not
        # outvote it); an estimator left with none takes no part (the combination rejects it)
        gz_sign = 0.0
        if np.isfinite(self.gz_rad_s) and abs(self.gz_rad_s) > k_sigma * self.gz_sigma_rad_s:
            gz_sign = math.copysign(1.0, self.gz_rad_s)
        allowed = {m: [r for r in opts if self.allows(r.spin_rad_s, r.sigma_rad_s, k_sigma)
                       and r.spin_rad_s * gz_sign >= 0]
                   for m, opts in options.items()}
        methods = [m for m, opts in allowed.items() if opts]
        if not methods:
            return self, {}
        scored = [(self._score(combo), combo)
                  for combo in itertools.product(*(allowed[m] for m in methods))]
        scored.sort(key=lambda sc: sc[0])
        best_score, best = scored[0]
        mean, sigma = self._mean(best)
        sign = math.copysign(1.0, mean) if np.isfinite(mean) and mean else 0.0
        other = [sc for sc, combo in scored if np.isfinite(self._mean(combo)[0])
                 and self._mean(combo)[0] * sign < 0]
        decisive = bool(self.sign) or np.isfinite(self.gz_rad_s) or not other or (
            other[0] - best_score >= JOINT_DECISIVE_CHI2)
        chosen = dict(zip(methods, best, strict=True))
        model = replace(self, spin_rad_s=mean, spin_sigma_rad_s=sigma, decisive=decisive,
                        readings={m: r.label for m, r in chosen.items()})
        return model, chosen

    def _mean(self, combo) -> tuple[float, float]:
        v = [r.spin_rad_s for r in combo]
        s = [r.sigma_rad_s for r in combo]
        if np.isfinite(self.gz_rad_s):
            v.append(self.gz_rad_s)
            s.append(self.gz_sigma_rad_s)
        w = 1.0 / np.square(np.asarray(s))
        if not np.all(np.isfinite(w)) or w.sum() <= 0:
            return float("nan"), float("nan")
        mean = float(np.sum(w * np.asarray(v)) / w.sum())
        return mean, float(1.0 / math.sqrt(w.sum()))

    def _score(self, combo) -> float:
        """The readings' own costs plus their pairwise disagreement (gz included).

        Each pair adds ``(x_i - x_j)^2 / (s_i^2 + s_j^2)``, capped at
        ``AGREEMENT_CAP_CHI2``: one estimator far from everything (a wrong line
        elsewhere, a clock error between gz and the others) adds the same to every
        assignment instead of steering the choice, and no mean is needed that it
        could pull.
        """
        v = [(r.spin_rad_s, r.sigma_rad_s) for r in combo]
        if np.isfinite(self.gz_rad_s):
            v.append((self.gz_rad_s, self.gz_sigma_rad_s))
        agreement = sum(min((a - b) ** 2 / (sa * sa + sb * sb), AGREEMENT_CAP_CHI2)
                        for (a, sa), (b, sb) in itertools.combinations(v, 2))
        return float(agreement + sum(r.cost_chi2 for r in combo))

    def reread(self, method: str, freq_rad_s: float, freq_sigma_rad_s: float,
               ref_rad_s: float, ref_sigma_rad_s: float,
               k_sigma: float = 3.0) -> tuple[str, float, float] | None:
        """The other line of ``method``'s signal that a frequency matches at spin ``ref_rad_s``.

        ``freq_rad_s`` is the frequency the estimator followed (the accelerometer's
        "air" line, the gyro phase's rate, the magnetometer's phase rate). Each of
        that signal's other lines (accelerometer: wobble, harmonic; gyro: nutation,
        precession; magnetometer: the field's nutation line) implies a
        spin; the first that agrees with the reference within ``k_sigma`` (and
        3 %) is returned as (line, spin, sigma), the sigma including I3/I1's
        where the line involves it. None when no other line matches.
        """
        k = self.nutation_k
        lines = {"accel_fit": (("accel wobble", k), ("accel harmonic", 2.0 * k)),
                 "gyro_phase": (("gyro nutation", k), ("gyro precession", -1.0)),
                 "mag_phase": (("mag nutation", k),)}.get(method, ())
        for name, per_spin in lines:
            spin = freq_rad_s / per_spin
            sigma = abs(freq_sigma_rad_s / per_spin)
            if "precession" in name:
                # the precession line follows the flight frame, not the world (as the
                # gyro phase's own precession reading)
                sigma = math.hypot(sigma, PRECESSION_REL * spin, FRAME_TURN_RAD_S)
            else:
                sigma = math.hypot(sigma, spin * self.inertia_ratio_sigma / k)
            tol = max(k_sigma * math.hypot(sigma, ref_sigma_rad_s), 0.03 * abs(ref_rad_s))
            if abs(spin - ref_rad_s) <= tol:
                return name, float(spin), float(sigma)
        return None

    def with_measured_ratio(self, ratio: float, sigma: float) -> SignalModel:
        """The model with I3/I1 measured by this flight (where it could be)."""
        if not (np.isfinite(ratio) and np.isfinite(sigma) and ratio > 1.0):
            return self
        return replace(self, inertia_ratio=float(ratio), inertia_ratio_sigma=float(sigma),
                       inertia_ratio_source="measured")


def from_gyro_z(gz, inertia_ratio: float, inertia_ratio_sigma: float,
                gyro_offset_rad_s: complex = 0j) -> SignalModel:
    """The model's constraints from the gyro-z estimate (a ``SpinEstimate``)."""
    model = SignalModel(inertia_ratio, inertia_ratio_sigma, gyro_offset_rad_s=gyro_offset_rad_s)
    if gz is None:
        return model
    if gz.valid and np.isfinite(gz.sigma_rad_s):
        # a measurement: it enters the joint score with its sigma (a valid gz near zero
        # does not fix a sign by itself)
        return replace(model, gz_rad_s=float(gz.spin_rad_s), gz_sigma_rad_s=float(gz.sigma_rad_s))
    d = gz.diagnostics
    if not d.get("saturated"):
        return model
    sign = float(d.get("clip_sign", 0.0))
    level = float(d.get("clip_level_rad_s", 0.0))
    # the bound is on the window's mean (the combination compares window means with it)
    bound = float(d.get("mean_bound_rad_s", level))
    text = f"gz clipped {'+' if sign > 0 else '-'}{level:.2f} rad/s" if sign else ""
    return replace(model, sign=sign, min_abs_spin_rad_s=bound if sign else 0.0, constraint=text)
