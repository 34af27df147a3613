"""The registry of category generators and :func:`make_object`, the one way to build an object.

``make_object`` draws (or takes) a category's parameters, builds its parts and regions and moves
them into the object frame: lowest point at z = 0, footprint (bounding box in x, y) centred on
the z axis.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Mapping

import numpy as np

from openad_gym.objects import containers, electronics, furniture, kitchen_tools, wearables
from openad_gym.objects.base import ObjectInstance, Part, Region
from openad_gym.objects.generator import ObjectGenerator
from openad_gym.objects.geometry import parts_bounds
from openad_gym.vocabulary import CATEGORIES, CATEGORY_AFFORDANCES, check_category

GENERATOR_VERSION = "1"
"""Bumped whenever a generator's geometry or labels change (recorded in dataset metadata)."""

_FAMILIES = (containers, kitchen_tools, electronics, wearables, furniture)


def _collect() -> dict[str, ObjectGenerator]:
    found: dict[str, ObjectGenerator] = {}
    for module in _FAMILIES:
        for value in vars(module).values():
            if isinstance(value, type) and issubclass(value, ObjectGenerator) and value is not ObjectGenerator:
                if value.__module__ == module.__name__:
                    found[value.category] = value()
    missing = [c for c in CATEGORIES if c not in found]
    if missing:
        raise RuntimeError(f"object registry: no generator for {missing}")
    return {c: found[c] for c in CATEGORIES}


GENERATORS: dict[str, ObjectGenerator] = _collect()
CATEGORY_NAMES: tuple[str, ...] = tuple(GENERATORS)
"""All 23 categories, in ``vocabulary.CATEGORIES`` order."""


def get_generator(name: str) -> ObjectGenerator:
    """The generator of a category (ValueError listing the known ones for an unknown name)."""
    return GENERATORS[check_category(name)]


def _as_rng(rng: np.random.Generator | int | None) -> tuple[np.random.Generator, int | None]:
    if isinstance(rng, np.random.Generator):
        return rng, None
    if rng is None:
        return np.random.default_rng(), None
    if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool):
        if rng < 0:
            raise ValueError(f"make_object: seed must be >= 0, got {rng}")
        return np.random.default_rng(int(rng)), int(rng)
    raise ValueError(f"make_object: rng must be a numpy Generator, an int seed or None, got {rng!r}")


def _shift(item: Part | Region, offset: np.ndarray) -> Part | Region:
    return replace(item, pos=tuple(float(v) for v in np.asarray(item.pos) + offset))


def make_object(category: str, rng: np.random.Generator | int | None = None,
                params: Mapping[str, float] | None = None) -> ObjectInstance:
    """Build one object of ``category`` with drawn (or given) parameters, in the object frame.

    ``rng`` is a Generator, an int seed (stored as the instance's ``seed``) or None (fresh
    entropy); it is not used when ``params`` is given. Bad ``params`` raise ValueError naming
    the key.
    """
    gen = get_generator(category)
    generator, seed = _as_rng(rng)
    checked = gen.check_params(params) if params is not None else gen.sample_params(generator)
    parts, regions = gen.build(checked)
    lo, hi = parts_bounds(parts)
    offset = np.array([-(lo[0] + hi[0]) / 2.0, -(lo[1] + hi[1]) / 2.0, -lo[2]])
    parts = tuple(_shift(p, offset) for p in parts)
    regions = tuple(_shift(r, offset) for r in regions)
    allowed = set(CATEGORY_AFFORDANCES[category])
    stray = sorted({r.affordance for r in regions} - allowed)
    if stray:
        raise RuntimeError(f"{category} generator labels {stray}, not among its affordances {sorted(allowed)}")
    return ObjectInstance(category=category, params=checked, parts=parts, regions=regions, seed=seed,
                          meta={"generator_version": GENERATOR_VERSION})
