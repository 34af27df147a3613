"""The object registry: all 23 categories, seeded parameters, the object frame, clear errors."""

from __future__ import annotations

import numpy as np
import pytest

from openad_gym.objects.base import ObjectInstance
from openad_gym.objects.registry import CATEGORY_NAMES, get_generator, make_object
from openad_gym.vocabulary import CATEGORIES, CATEGORY_AFFORDANCES, TABLETOP_CATEGORIES, TRAIN_LABELS


def _part_array(obj: ObjectInstance) -> np.ndarray:
    return np.array([[*p.size, *p.pos, *p.quat, p.density, p.friction, *p.rgba] for p in obj.parts])


def test_all_categories_in_vocabulary_order():
    assert CATEGORY_NAMES == CATEGORIES
    assert len(CATEGORY_NAMES) == 23
    for name in CATEGORY_NAMES:
        gen = get_generator(name)
        assert gen.category == name
        assert len(gen.PARAMS) >= 3


def test_unknown_category_lists_the_known_ones():
    with pytest.raises(ValueError, match=r"unknown category 'Teapot'.*Bag, Bed"):
        make_object("Teapot", 0)
    with pytest.raises(ValueError, match="unknown category"):
        get_generator("mug")


@pytest.mark.parametrize("category", CATEGORY_NAMES)
def test_same_seed_same_bytes_and_seeds_differ(category):
    a, b = make_object(category, 7), make_object(category, 7)
    assert a.params == b.params and a.seed == 7
    assert [p.name for p in a.parts] == [p.name for p in b.parts]
    assert _part_array(a).tobytes() == _part_array(b).tobytes()
    assert a.regions == b.regions
    # Different seeds give visibly different shapes: some parameter moves by >= 10 % of its range.
    gen = get_generator(category)
    others = [make_object(category, s) for s in (8, 9, 10)]
    for other in others:
        rel = [abs(other.params[k] - a.params[k]) / (hi - lo) for k, (lo, hi) in gen.PARAMS.items()]
        assert max(rel) > 0.1
    # A generator passed in is consumed, an explicit params dict rebuilds the same object.
    rebuilt = make_object(category, params=a.params)
    assert _part_array(rebuilt).tobytes() == _part_array(a).tobytes()


@pytest.mark.parametrize("category", CATEGORY_NAMES)
def test_object_frame_and_size(category):
    for seed in range(4):
        obj = make_object(category, np.random.default_rng(seed))
        lo, hi = obj.bounds()
        assert lo[2] == pytest.approx(0.0, abs=1e-12)
        assert (lo[:2] + hi[:2]) == pytest.approx([0.0, 0.0], abs=1e-12)
        extent = hi - lo
        if category in TABLETOP_CATEGORIES:
            assert 0.005 < extent.max() < 0.7, extent
        else:  # furniture at model scale: fits on a table
            assert 0.08 < extent.max() < 0.35, extent
        assert all(100.0 <= p.density <= 8000.0 for p in obj.parts)
        assert all(0.3 <= p.friction <= 1.2 for p in obj.parts)
        assert {r.affordance for r in obj.regions} == set(CATEGORY_AFFORDANCES[category])
        assert len({p.name for p in obj.parts}) == len(obj.parts)


@pytest.mark.parametrize("category", CATEGORY_NAMES)
def test_every_affordance_appears_on_sampled_surfaces(category):
    for seed in range(3):
        obj = make_object(category, seed)
        pts, nrm = obj.sample_surface(2048, np.random.default_rng(seed))
        hard = obj.hard_labels(pts, nrm)
        soft = obj.soft_labels(pts, nrm)
        assert soft.shape == (2048, 18) and soft.min() >= 0 and soft.max() <= 1
        present = {TRAIN_LABELS[i] for i in np.unique(hard)}
        for aff in CATEGORY_AFFORDANCES[category]:
            assert aff in present, f"{category} seed {seed}: {aff} missing ({present})"
        assert present <= set(CATEGORY_AFFORDANCES[category]) | {"none"}


def test_malformed_params_name_the_key():
    good = make_object("Mug", 0).params
    with pytest.raises(ValueError, match="missing param 'height'"):
        make_object("Mug", params={k: v for k, v in good.items() if k != "height"})
    with pytest.raises(ValueError, match="unknown param 'colour'"):
        make_object("Mug", params={**good, "colour": 1.0})
    with pytest.raises(ValueError, match="'radius' must be a number"):
        make_object("Mug", params={**good, "radius": "wide"})
    with pytest.raises(ValueError, match="'radius' must be finite"):
        make_object("Mug", params={**good, "radius": float("nan")})
    with pytest.raises(ValueError, match=r"'height'=2.0 outside its range"):
        make_object("Mug", params={**good, "height": 2.0})
    with pytest.raises(ValueError, match="'segments' must be a whole number"):
        make_object("Mug", params={**good, "segments": 15.5})
    with pytest.raises(ValueError, match="params must be a dict"):
        make_object("Mug", params=[1, 2])
    with pytest.raises(ValueError, match="rng must be"):
        make_object("Mug", rng="seed")
    with pytest.raises(ValueError, match="seed must be >= 0"):
        make_object("Mug", rng=-1)
