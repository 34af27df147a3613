"""OpenAD affordance detection: text encoders, point backbones, head, training, evaluation.

The public entry point is :class:`AffordanceDetector` (``load(path or "default")``,
``predict(points, labels)``); it is imported lazily so that ``import openad_gym.affordance``
stays cheap.
"""

from __future__ import annotations

__all__ = ["AffordanceDetector", "ModelConfig", "OpenADModel", "load_text_encoder"]


def __getattr__(name: str):
    if name == "AffordanceDetector":
        from openad_gym.affordance.detector import AffordanceDetector

        return AffordanceDetector
    if name in ("ModelConfig", "OpenADModel"):
        from openad_gym.affordance import model

        return getattr(model, name)
    if name == "load_text_encoder":
        from openad_gym.affordance.text import load_text_encoder

        return load_text_encoder
    raise AttributeError(f"module 'openad_gym.affordance' has no attribute {name!r}")
