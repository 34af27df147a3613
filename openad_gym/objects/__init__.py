"""openad_gym.objects: procedural affordance objects built from MuJoCo primitives.

``make_object(category, rng)`` builds an :class:`ObjectInstance` (parts + labelled regions);
``openad_gym.objects.mjcf`` puts it into a MuJoCo model; ``ObjectInstance.soft_labels`` is the
project's one labelling function.
"""

from openad_gym.objects.base import ObjectInstance, Part, Region, hard_from_soft
from openad_gym.objects.registry import CATEGORY_NAMES, GENERATOR_VERSION, get_generator, make_object

__all__ = [
    "CATEGORY_NAMES", "GENERATOR_VERSION", "ObjectInstance", "Part", "Region", "get_generator",
    "hard_from_soft", "make_object",
]
