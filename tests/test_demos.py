"""``openad-gym demos collect``: the scripted planner's episodes as a Minari dataset, read back by Minari."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

minari = pytest.importorskip("minari")

from openad_gym.agents.demos import (CollectSettings, collect, dataset_env, episode_metadata,  # noqa: E402
                                     load_demos, record_episode)
from openad_gym.agents.evaluate import env_categories, env_task_affordances, load_goals, plan_episodes  # noqa: E402
from openad_gym.agents.scripted_touch import ScriptedTouchPolicy  # noqa: E402
from openad_gym.cli import main  # noqa: E402
from openad_gym.envs.sampler import plan_options  # noqa: E402

pytestmark = pytest.mark.xdist_group("demos")  # its module fixture is built once, on one worker


ENV = "OpenADTouch-v0"
ID = "openad/touch-scripted-v0"
EPISODES = 3
PLAN_SEED = 5  # press / Keyboard, stab / Knife, contain / Bag: the planner misses the last


def _settings(root: Path, **kw) -> CollectSettings:
    return CollectSettings(**({"env_id": ENV, "episodes": EPISODES, "seed": PLAN_SEED, "perception": "oracle", "root": root,
                               "progress_bar": False} | kw))


def test_demos_default_to_seeds_off_the_evaluation_seeds():
    from openad_gym.agents.demos import DEMO_SEED

    assert CollectSettings(env_id=ENV).seed == DEMO_SEED >= 10_000


def _rerun(episodes: int = EPISODES, seed: int = PLAN_SEED):
    """What the env and the planner produce on the collection's seeds, recorded independently."""
    env = gym.make(ENV, obs_mode="state", reward_mode="dense", perception="oracle")
    policy = ScriptedTouchPolicy()
    plans = plan_episodes(load_goals("train"), env_categories(env), episodes, seed, env_task_affordances(env))
    eps = [(plan, record_episode(env, policy, plan.seed, plan_options(plan))) for plan in plans]
    env.close()
    return eps


@pytest.fixture(scope="module")
def collected(tmp_path_factory):
    root = tmp_path_factory.mktemp("minari")
    result = collect(_settings(root, keep_all=True))
    return root, result


def test_minari_loads_every_episode_with_the_env_spaces_and_goals(collected, monkeypatch):
    root, result = collected
    assert (result.tried, result.kept, result.path) == (EPISODES, EPISODES, root / ID)
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    ds = minari.load_dataset(ID)  # Minari's own loader, from the local folder only
    assert ID in minari.list_local_datasets()
    env = gym.make(ENV, obs_mode="state", perception="oracle")
    assert ds.total_episodes == EPISODES and ds.observation_space == env.observation_space
    assert ds.action_space == env.action_space
    metas = episode_metadata(ds)
    for ep, meta, (plan, rec) in zip(ds.iterate_episodes(), metas, _rerun()):
        assert set(ep.observations) == set(env.observation_space.spaces)
        for key, space in env.observation_space.spaces.items():
            assert ep.observations[key].shape == (len(ep.rewards) + 1, *space.shape)
        assert np.all(ep.actions >= -1.0) and np.all(ep.actions <= 1.0)
        assert all(env.action_space.contains(a) for a in ep.actions)
        assert (meta["goal"], meta["affordance"], meta["category"]) == (plan.goal.phrase, plan.goal.affordance,
                                                                        plan.category)
        assert meta["seed"] == plan.seed and meta["options"] == plan_options(plan)
        assert meta["success"] == bool(rec.successes.any()) == bool(ep.infos["is_success"].any())
        # the dataset holds exactly what the env produced on these seeds
        for key in env.observation_space.spaces:
            np.testing.assert_array_equal(ep.observations[key], rec.observations[key])
        np.testing.assert_array_equal(ep.actions, rec.actions)
        np.testing.assert_array_equal(ep.rewards, rec.rewards)
        np.testing.assert_array_equal(ep.terminations, rec.terminations)
        np.testing.assert_array_equal(ep.truncations, rec.truncations)
    assert [m["success"] for m in metas] == [True, True, False]  # the planner's outcome on these seeds
    env.close()


def test_without_all_only_successes_are_kept_and_the_env_is_recorded(tmp_path):
    result = collect(_settings(tmp_path))
    ds = load_demos(ID, tmp_path)
    assert (result.tried, result.kept, result.successes) == (EPISODES, 2, 2)
    assert [m["plan_index"] for m in episode_metadata(ds)] == [0, 1]
    assert all(m["success"] for m in episode_metadata(ds))
    env_id, kwargs = dataset_env(ds)
    assert env_id == ENV and kwargs == {"obs_mode": "state", "reward_mode": "dense", "perception": "oracle"}
    assert load_demos(tmp_path / ID).total_episodes == 2  # a folder works as well as an id
    assert ds.storage.metadata["openad_gym"]["success_rate"] == pytest.approx(2 / 3)


def test_a_relative_root_is_the_folder_it_names(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = collect(_settings(Path("rel/minari"), episodes=1))
    assert result.kept == 1 and load_demos(ID, Path("rel/minari")).total_episodes == 1
    assert (tmp_path / "rel/minari" / ID / "data" / "0").is_dir()


def test_an_existing_dataset_is_refused_without_overwrite_and_kept_when_interrupted(collected, tmp_path):
    root, _ = collected
    with pytest.raises(FileExistsError, match="already exists.*--overwrite"):
        collect(_settings(root))

    class Interrupting(ScriptedTouchPolicy):
        """The planner, stopped by Ctrl-C in the second episode."""

        def __init__(self):
            super().__init__()
            self.calls = 0

        def act(self, obs):
            self.calls += 1
            if self.calls == 30:
                raise KeyboardInterrupt
            return super().act(obs)

    before = sorted(p.relative_to(root) for p in root.rglob("*"))
    result = collect(_settings(root, overwrite=True), policy_factory=lambda env: Interrupting())
    assert result.interrupted and result.path is None and result.tried == 1
    assert sorted(p.relative_to(root) for p in root.rglob("*")) == before  # no temp folder, old data intact
    assert load_demos(ID, root).total_episodes == EPISODES
    fresh = collect(_settings(tmp_path / "new"), policy_factory=lambda env: Interrupting())
    assert fresh.interrupted and not (tmp_path / "new" / ID).exists()
    assert not [p for p in (tmp_path / "new").rglob("*") if p.name.endswith(".tmp")]


def test_depth_observations_keep_the_affordance_mask_losslessly(tmp_path):
    collect(_settings(tmp_path, episodes=1, keep_all=True, env_kwargs={"obs_mode": "depth"}))
    ds = load_demos(ID, tmp_path)
    ep, meta = ds[0], episode_metadata(ds)[0]
    env = gym.make(ENV, obs_mode="depth", reward_mode="dense", perception="oracle")
    rec = record_episode(env, ScriptedTouchPolicy(), meta["seed"], meta["options"])
    env.close()
    assert ep.observations["affordance_mask"].dtype == np.uint8 and ep.observations["affordance_mask"].any()
    for key in ("affordance_mask", "depth"):  # images are stored as arrays, not JPEG
        np.testing.assert_array_equal(ep.observations[key], rec.observations[key])


def test_bad_settings_are_named(tmp_path):
    with pytest.raises(ValueError, match="episodes.*got 0"):
        _settings(tmp_path, episodes=0)
    with pytest.raises(ValueError, match="'CartPole-v1'.*not an openad-gym env"):
        _settings(tmp_path, env_id="CartPole-v1")
    with pytest.raises(ValueError, match="unknown perception 'lidar'"):
        _settings(tmp_path, perception="lidar")
    with pytest.raises(ValueError, match="bad dataset id 'no version'"):
        _settings(tmp_path, dataset_id="no version")
    with pytest.raises(ValueError, match="perception='oracle'.*--perception"):
        _settings(tmp_path, env_kwargs={"perception": "oracle"})
    with pytest.raises(FileNotFoundError, match="no Minari dataset 'openad/none-v0'"):
        load_demos("openad/none-v0", tmp_path)


def test_cli_collects_and_reports_errors(tmp_path, capsys):
    assert main(["demos", "collect", "--env", ENV, "--episodes", "1", "--perception", "oracle",
                 "--root", str(tmp_path), "--dataset-id", "test/one-v0", "--no-progress"]) == 0
    assert "kept 1 of 1 episodes" in capsys.readouterr().out
    assert main(["demos", "info", "--dataset", "test/one-v0", "--root", str(tmp_path)]) == 0
    assert "test/one-v0: 1 episodes" in capsys.readouterr().out
    assert main(["demos", "collect", "--env", ENV, "--episodes", "0", "--root", str(tmp_path)]) == 2
    assert "episodes (--episodes) must be an integer >= 1, got 0" in capsys.readouterr().err
    assert main(["demos", "collect", "--env", ENV, "--episodes", "1", "--perception", "oracle",
                 "--root", str(tmp_path), "--dataset-id", "test/one-v0"]) == 2
    assert "already exists" in capsys.readouterr().err


def _no_episode(env):
    pytest.fail("an episode ran before the bad path was refused")


def test_a_root_or_namespace_that_is_a_file_is_refused_by_name_before_any_episode(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("not a folder")
    with pytest.raises(FileExistsError, match=f"--root {afile} is a file, not a folder"):
        collect(_settings(afile), policy_factory=_no_episode)
    with pytest.raises(NotADirectoryError, match=f"--root {afile}/sub: {afile} is a file"):
        collect(_settings(afile / "sub"), policy_factory=_no_episode)
    (tmp_path / "root").mkdir()
    (tmp_path / "root" / "openad").write_text("")  # where the namespace folder goes
    with pytest.raises(NotADirectoryError, match=f"dataset {ID} .*: {tmp_path}/root/openad is a file"):
        collect(_settings(tmp_path / "root"), policy_factory=_no_episode)
    assert afile.read_text() == "not a folder" and sorted(tmp_path.iterdir()) == [afile, tmp_path / "root"]
    assert main(["demos", "collect", "--env", ENV, "--episodes", "1", "--root", str(afile), "--no-progress"]) == 2
    assert f"--root {afile} is a file, not a folder" in capsys.readouterr().err
    assert main(["demos", "info", "--dataset", ID, "--root", str(afile)]) == 2
    assert f"--root {afile} is a file, not a folder of datasets" in capsys.readouterr().err


def _copy_dataset(collected, tmp_path: Path) -> Path:
    """A copy of the module's 3-episode dataset (its ``data`` folder), to damage."""
    import shutil

    root, _ = collected
    shutil.copytree(root, tmp_path / "root")
    return tmp_path / "root" / ID / "data"


def test_info_reads_every_episode_and_names_a_truncated_or_short_one(collected, tmp_path, capsys):
    import pyarrow as pa

    from openad_gym.agents.demos import read_episodes

    data = _copy_dataset(collected, tmp_path)
    root = tmp_path / "root"
    assert main(["demos", "info", "--dataset", ID, "--root", str(root)]) == 0
    assert f"{ID}: {EPISODES} episodes" in capsys.readouterr().out
    part = data / "1" / "part-0.arrow"
    part.write_bytes(part.read_bytes()[: part.stat().st_size // 2])  # a truncated copy, a full disk
    assert main(["demos", "info", "--dataset", ID, "--root", str(root)]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and f"dataset {ID}: episode 1 cannot be read ({data / '1'})" in captured.err
    with pytest.raises(ValueError, match="episode 1 cannot be read.*Not an Arrow file"):
        list(read_episodes(load_demos(ID, root)))
    part.write_bytes((collected[0] / ID / "data" / "1" / "part-0.arrow").read_bytes())  # episode 1 whole again
    short = data / "2" / "part-0.arrow"
    table = pa.ipc.open_file(pa.memory_map(str(short))).read_all()
    with pa.ipc.new_file(str(short) + ".new", table.schema) as writer:
        writer.write_table(table.slice(0, 5))  # episode 2 parses, but has 4 steps where its metadata says more
    Path(str(short) + ".new").replace(short)
    steps = episode_metadata(load_demos(ID, root))[2]["total_steps"]
    with pytest.raises(ValueError, match=rf"episode 2 \(.*data/2\) is damaged: its metadata says "
                                         rf"total_steps={steps}, its data holds 4 rewards \(expected {steps}\)"):
        list(read_episodes(load_demos(ID, root)))
    assert main(["demos", "info", "--dataset", ID, "--root", str(root)]) == 2
    assert "episode 2" in capsys.readouterr().err
    (data / "0" / "metadata.json").write_text("{")
    with pytest.raises(ValueError, match=f"dataset {ID}: the metadata of episode 0 cannot be read"):
        episode_metadata(load_demos(ID, root))


def test_a_missing_episode_folder_or_file_is_named_with_its_dataset(collected, tmp_path, capsys):
    import shutil

    data = _copy_dataset(collected, tmp_path)
    root = tmp_path / "root"
    (data / "2" / "part-0.arrow").unlink()
    with pytest.raises(FileNotFoundError, match=rf"dataset {ID} \(.*\) is damaged: episode 2 \(of the 3 its "
                                                rf"metadata counts\) is missing: its folder .*/2 holds no .arrow"):
        load_demos(ID, root)
    (data / "1" / "metadata.json").unlink()
    with pytest.raises(FileNotFoundError, match=r"episode 1 .* its metadata file .*/1/metadata.json is missing"):
        load_demos(data)
    shutil.rmtree(data / "1")
    for argv in (["info", "--dataset", ID, "--root", str(root)],
                 ["bc", "--dataset", ID, "--root", str(root), "--out", str(tmp_path / "bc"), "--no-progress"]):
        assert main(["demos", *argv]) == 2
        assert f"dataset {ID} ({data}) is damaged: episode 1 (of the 3 its metadata counts) is missing: its folder " \
               f"{data / '1'} is missing" in capsys.readouterr().err
    assert not (tmp_path / "bc").exists()
