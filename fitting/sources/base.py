"""One interface for every BRDF the workbench can display, fit or render from.

Analytic stacks, measured tables and simulations all answer the same questions: the value
f_c(wi, wo) per channel, where that value is valid, and a set of samples to fit against,
each with the solid angle it stands for. A stack file stores a source's :meth:`reference`
(path and sha256 for files, model and parameters for simulations) so a fit can be traced
back to its data. The sources themselves live beside this module: an analytic stack in
:mod:`fitting.sources.stack_source`, files and simulations in their own modules.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..evaluate import Directions

#: Samples need both directions at least this far above the horizon (in cosine): a table node
#: at exactly 90 degrees carries no reflected light (cos = 0) and lobes with 1/cos factors are
#: singular there, so such nodes would dominate an unweighted error with nothing measured.
MIN_SAMPLE_COS = 1e-6


class SourceError(ValueError):
    """A source that cannot be read or evaluated; the message names the file and the problem."""


@dataclass(frozen=True)
class SampleSet:
    """Samples of a source for fitting and error reporting.

    ``wi``, ``wo``: (N, 3) unit vectors in the local frame. ``values``: (N, C) BRDF values in
    1/sr. ``weights``: (N,) the solid-angle measure d(wi) d(wo) each sample stands for (for an
    isotropic table, integrated over the azimuth it represents), so that
    ``sum(weights * g(samples))`` approximates the integral of g over the domain the samples
    cover. Only valid samples are ever included. A set is never changed once made (code that
    wants other values makes a new set), which is what lets :attr:`memo` keep arrays derived
    from it.
    """

    wi: np.ndarray
    wo: np.ndarray
    values: np.ndarray
    weights: np.ndarray
    #: Where the set holds each sample's mirror image: ``mirror()[i]`` is the index of the sample
    #: at (M wo_i, M wi_i), M the mirror y -> -y, and -1 where the set has none (or i where the
    #: sample is its own). A reciprocal, mirror-symmetric BRDF (``Stack.mirror_symmetric``) has
    #: the same value at both, so the error report evaluates a model at one sample of each pair.
    #: A function, called when first needed; None where the set does not know (subsets).
    mirror: Callable[[], np.ndarray] | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        n = len(self.values)
        if self.wi.shape != (n, 3) or self.wo.shape != (n, 3) or self.weights.shape != (n,):
            raise ValueError(f"inconsistent sample set: wi {self.wi.shape}, wo {self.wo.shape}, "
                             f"values {self.values.shape}, weights {self.weights.shape}")

    def __len__(self) -> int:
        return len(self.values)

    @cached_property
    def memo(self) -> dict:
        """Arrays derived from this set alone (metric weights, the data side of the log metric,
        direction components), kept by the code that derives them: a fit reports its errors on
        all samples of a source, so repeated fits of one set share that work."""
        return {}

    @property
    def directions(self) -> Directions:
        """The pairs as :class:`fitting.evaluate.Directions` (float64), made once per set."""
        if "directions" not in self.memo:
            self.memo["directions"] = Directions(self.wi, self.wo, np.float64)
        return self.memo["directions"]

    @property
    def channels(self) -> int:
        return self.values.shape[1]

    def subset(self, index: np.ndarray) -> SampleSet:
        """The samples at ``index``, weights rescaled so they still cover the same measure."""
        index = np.asarray(index)
        scale = self.weights.sum() / max(self.weights[index].sum(), np.finfo(float).tiny)
        return SampleSet(self.wi[index], self.wo[index], self.values[index], self.weights[index] * scale)


class Source(ABC):
    """A BRDF given in any form."""

    #: Short human-readable name (file name, model name).
    name: str
    channel_names: tuple[str, ...]

    @property
    def channels(self) -> int:
        return len(self.channel_names)

    @property
    @abstractmethod
    def isotropic(self) -> bool:
        """True when f depends on the azimuths only through their difference."""

    @abstractmethod
    def eval(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        """f (..., C) for unit vectors (..., 3); NaN where the source has no valid value."""

    def valid(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        """Where :meth:`eval` has a value (both directions above the horizon, data present)."""
        return np.all(np.isfinite(self.eval(wi, wo)), axis=-1)

    @abstractmethod
    def samples(self, count: int | None = None, seed: int = 0) -> SampleSet:
        """Valid samples to fit against: all of them when ``count`` is None, else a stratified
        subset of about ``count`` whose weights still integrate over the whole domain."""

    @abstractmethod
    def reference(self) -> dict:
        """What a stack file stores to find this source again."""

    def describe(self) -> dict:
        """Facts for ``python -m fitting info``: kind, channels, size, ranges."""
        return {"name": self.name, "kind": type(self).__name__, "channels": list(self.channel_names),
                "isotropic": self.isotropic, "reference": self.reference()}
