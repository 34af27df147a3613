"""Registers OpenADTouch-v0 and OpenADGrasp-v0 with Gymnasium (called by ``import openad_gym``).

Entry points are strings, so registering costs nothing: MuJoCo, mink and torch load only when an
env is made. ``register_all`` is idempotent (a second call, or a re-import, changes nothing).

Each id's registered keywords (:data:`ENV_DEFAULTS`, Gymnasium's ``spec.kwargs``) make
``gymnasium.make(id)`` with no keywords the configuration the shipped policy of that id was
trained on (``assets/policies/<id>/policy.json``; ``tests/test_shipped_policies.py`` holds them
to it); every other keyword takes :class:`~openad_gym.envs.config.EnvConfig`'s default.
"""

from __future__ import annotations

from typing import Any

import gymnasium

TOUCH_ID = "OpenADTouch-v0"
GRASP_ID = "OpenADGrasp-v0"

TOUCH_MAX_STEPS = 100
"""Touch: 100 steps of 50 ms (5 s); the 2 cm-a-step arm crosses the workspace in about 30 steps."""

GRASP_MAX_STEPS = 200
"""Grasp: reach, align, close, lift 5 cm and hold 0.5 s; 200 steps (10 s) leave room for all five."""

ENV_SPECS: dict[str, tuple[str, int]] = {
    TOUCH_ID: ("openad_gym.envs.touch:OpenADTouchEnv", TOUCH_MAX_STEPS),
    GRASP_ID: ("openad_gym.envs.grasp:OpenADGraspEnv", GRASP_MAX_STEPS),
}


ENV_DEFAULTS: dict[str, dict[str, Any]] = {
    TOUCH_ID: {},
    # the grasp primitive (envs/config.py: GRASP_PRIMITIVE), the planned grasp in the obs (envs/grasp_proposal.py)
    # the controller's commanded target in the obs (command_obs: tcp_command) and the gap from it to the
    # proposal on a centimetre scale (proposal_near: grasp_near); top-down or horizontal grasps, an
    # action entry choosing (grasp_approach: auto), so bodies (wrap_grasp) are goals too
    GRASP_ID: {"control_mode": "pd_ee_delta_pos_yaw_grasp", "grasp_proposal": True, "command_obs": True,
               "proposal_near": True, "grasp_approach": "auto"},
}
"""Per-id defaults that differ from ``EnvConfig``'s: what ``gymnasium.make(id)`` adds under the
caller's keywords (``gymnasium.make("OpenADGrasp-v0", control_mode="pd_ee_delta_pos",
grasp_approach="top")`` gives the 4-entry top-down action)."""


VECTOR_ENTRY_POINTS: dict[str, str] = {
    TOUCH_ID: "openad_gym.envs.vector:touch_vector_env",
    GRASP_ID: "openad_gym.envs.vector:grasp_vector_env",
}
"""``gymnasium.make_vec(id, num_envs)`` without a mode (or ``vectorization_mode="vector_entry_point"``):
one process, resets scored in one detector pass (envs/vector.py)."""


def register_all() -> None:
    """Register every openad-gym env id that is not registered yet."""
    for env_id, (entry_point, max_steps) in ENV_SPECS.items():
        if env_id in gymnasium.registry:
            continue
        # No PassiveEnvChecker: it marks its first reset checked before calling the env, so a refused
        # first reset (an unreachable goal) broke every later step; tests/test_env.py runs
        # Gymnasium's full check_env on both envs instead.
        gymnasium.register(id=env_id, entry_point=entry_point, max_episode_steps=max_steps,
                           vector_entry_point=VECTOR_ENTRY_POINTS[env_id], kwargs=dict(ENV_DEFAULTS[env_id]),
                           disable_env_checker=True)
