"""Gymnasium environments OpenADTouch-v0 and OpenADGrasp-v0.

    import gymnasium as gym, openad_gym
    env = gym.make("OpenADTouch-v0", obs_mode="state", perception="detector", goal_set="train")
    obs, info = env.reset(seed=0, options={"category": "Mug", "goal": "grab"})

Modules: ``config`` (:class:`~openad_gym.envs.config.EnvConfig`, every make() keyword, validated
by name, and the placement check), ``base`` (the shared env), ``touch`` / ``grasp`` (the tasks),
``observations`` (spaces per ``obs_mode``), ``affordance_view`` (perception at reset, label sets), ``zoom`` (the zoomed depth view),
``rewards``, ``success``, ``ground_truth`` (the goal region from the labelling function),
``goals`` (goal sets), ``scripted`` (ground-truth scripted toucher), ``registration``, ``scene``.
"""
