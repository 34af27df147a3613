"""Gymnasium environments OpenADTouch-v0 and OpenADGrasp-v0.

    import gymnasium as gym, openad_gym
    env = gym.make("OpenADTouch-v0", obs_mode="state", perception="detector", goal_set="train")
    obs, info = env.reset(seed=0, options={"category": "Mug", "goal": "grab"})

Modules (docs/architecture.md): ``config`` (:class:`~openad_gym.envs.config.EnvConfig`, every make()
keyword, validated by name, and the placement check), ``base`` (composes the parts), ``touch`` /
``grasp`` (the tasks), ``sampler`` (the episode draw, shared with the evaluation), ``scene``,
``zoom`` + ``affordance_view`` (the perception step, label sets), ``control`` (action mapping,
failure checks), ``observations`` (spaces and the observation step), ``rendering``, ``rewards``,
``success``, ``ground_truth`` (the goal region from the labelling function), ``goals`` (goal
sets), ``scripted`` (ground-truth scripted toucher), ``registration``.
"""
