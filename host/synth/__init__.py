"""Synthetic recorder sessions with ground truth.

A session script (``session``: held, carried, wound up, thrown, flying,
caught, held again, many times) gives the disc's true motion on a fine grid;
flights come from the project's rigid-body simulator (``flight``). The
sensor model (``sensor``) samples that motion as the IMU and the sampler
would; ``output`` writes the card through the native recorder (or the
byte-identical Python writer) and ``generate`` ties it together with the
truth file. See docs/synthetic.md.
"""

from host.synth.generate import (
           TRUTH_FORMAT,
           CardResult,
           SynthConfig,
           SynthResult,
           synthesize,
           synthesize_card,
           truth_path,
           write,
)
from host.synth.sensor import SensorModel

__all__ = ["TRUTH_FORMAT", "CardResult", "SensorModel", "SynthConfig", "SynthResult",
           "synthesize", "synthesize_card", "truth_path", "write"]
