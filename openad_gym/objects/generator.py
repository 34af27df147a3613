"""The base class of a category generator: declared parameter ranges -> parts and regions.

A generator is a small class per category. It declares its shape parameters as uniform ranges
(``PARAMS``; names listed in ``INTEGER_PARAMS`` are drawn as whole numbers), draws them from a
seeded ``numpy.random.Generator`` and builds the parts and labelled regions from them.
"""

from __future__ import annotations

import math
from typing import ClassVar, Mapping

import numpy as np

from openad_gym.objects.base import Part, Region
from openad_gym.vocabulary import CATEGORY_AFFORDANCES


class ObjectGenerator:
    """Parameters -> parts -> labels for one category (subclass and fill in the class fields)."""

    category: ClassVar[str]
    PARAMS: ClassVar[dict[str, tuple[float, float]]]
    INTEGER_PARAMS: ClassVar[tuple[str, ...]] = ()

    def sample_params(self, rng: np.random.Generator) -> dict[str, float]:
        """Draw every parameter uniformly in its range (integers inclusive), in declared order."""
        params: dict[str, float] = {}
        for key, (lo, hi) in self.PARAMS.items():
            if key in self.INTEGER_PARAMS:
                params[key] = float(rng.integers(int(lo), int(hi) + 1))
            else:
                params[key] = float(rng.uniform(lo, hi))
        return params

    def check_params(self, params: Mapping[str, float]) -> dict[str, float]:
        """A validated float copy of ``params``; ValueError naming the first bad key."""
        if not isinstance(params, Mapping):
            raise ValueError(f"{self.category}: params must be a dict, got {type(params).__name__}")
        unknown = sorted(set(params) - set(self.PARAMS))
        if unknown:
            raise ValueError(f"{self.category}: unknown param {unknown[0]!r}; expected {list(self.PARAMS)}")
        out: dict[str, float] = {}
        for key, (lo, hi) in self.PARAMS.items():
            if key not in params:
                raise ValueError(f"{self.category}: missing param {key!r}; expected {list(self.PARAMS)}")
            try:
                value = float(params[key])
            except (TypeError, ValueError):
                raise ValueError(f"{self.category}: param {key!r} must be a number, got {params[key]!r}") from None
            if not math.isfinite(value):
                raise ValueError(f"{self.category}: param {key!r} must be finite, got {value}")
            if key in self.INTEGER_PARAMS and value != round(value):
                raise ValueError(f"{self.category}: param {key!r} must be a whole number, got {value}")
            tol = 1e-9 * max(1.0, abs(hi))
            if not lo - tol <= value <= hi + tol:
                raise ValueError(f"{self.category}: param {key!r}={value} outside its range [{lo}, {hi}]")
            out[key] = value
        return out

    def build(self, params: dict[str, float]) -> tuple[tuple[Part, ...], tuple[Region, ...]]:
        """Parts and labelled regions of the instance with these (validated) parameters."""
        raise NotImplementedError

    @property
    def affordances(self) -> tuple[str, ...]:
        """The affordances this category's regions carry."""
        return CATEGORY_AFFORDANCES[self.category]
