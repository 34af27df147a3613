"""Perception at reset: the detector path (a small untrained detector built here), label sets,
the zoomed view, re-perception after the object moved, and the oracle's agreement with the truth."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import openad_gym  # noqa: F401
from openad_gym.envs.affordance_view import goal_label_set, ground_truth_in_region

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def detector():
    from openad_gym.affordance.detector import AffordanceDetector
    from openad_gym.affordance.model import ModelConfig, OpenADModel
    from openad_gym.affordance.text import shared_text_encoder

    torch.manual_seed(0)
    model = OpenADModel(ModelConfig(backbone="fast", npoints=512)).eval()
    return AffordanceDetector.from_model(model, shared_text_encoder("minilm"))


def test_label_sets_put_the_goal_first():
    assert goal_label_set("grab", "goal+none") == ["grab", "none"]
    full = goal_label_set("grab", "goal+train+none")
    assert full[0] == "grab" and full[-1] == "none" and len(full) == 20 and "grasp" in full
    assert goal_label_set("grasp", "goal+train+none").count("grasp") == 1
    with pytest.raises(ValueError, match="unknown label_set"):
        goal_label_set("grasp", "all")


@pytest.mark.parametrize("label_set", ["goal+none", "goal+train+none"])
def test_detector_perception_gives_a_valid_observation(detector, label_set):
    env = gym.make("OpenADTouch-v0", detector=detector, label_set=label_set, num_points=256, obs_mode="pointcloud",
                   goal_embedding=True)
    obs, info = env.reset(seed=1, options={"category": "Mug", "goal": "grab"})
    assert env.observation_space.contains(obs)
    view = env.unwrapped.view
    assert view.visible and view.num_pixels > 500  # the zoomed view spends its pixels on the object
    probs = view.pixel_scores
    assert probs.shape == (view.num_pixels,) and np.all((probs >= 0) & (probs <= 1))
    assert obs["goal_embedding"].shape == (384,) and np.linalg.norm(obs["goal_embedding"]) > 0
    # the embedding is the encoder's for the phrase
    enc = detector.text_encoder.encode(["grab"])[0].numpy()
    np.testing.assert_allclose(obs["goal_embedding"], enc, rtol=1e-5)
    env.close()


def test_oracle_region_matches_the_labelling_function():
    env = gym.make("OpenADTouch-v0", perception="oracle", num_points=256)
    env.reset(seed=2, options={"category": "Mug", "goal": "grasp"})
    base = env.unwrapped
    truth = ground_truth_in_region(base.view, base.episode.obj, "grasp")
    np.testing.assert_array_equal(truth, base.view.pixel_in_region)
    assert 0 < truth.mean() < 0.6  # the handle is a part of the mug, not all of it
    env.close()


def test_perception_reruns_only_after_the_object_moved():
    env = gym.make("OpenADTouch-v0", perception="oracle", num_points=256)
    obs, info = env.reset(seed=4)
    assert info["perceptions"] == 1
    for _ in range(3):
        obs, r, term, trunc, info = env.step(np.zeros(4))
    assert info["perceptions"] == 1
    base = env.unwrapped
    adr = base.scene.object_qpos_adr
    base.scene.data.qpos[adr] += 0.06  # slide the object 6 cm
    base.scene.data.qvel[:] = 0.0
    obs, r, term, trunc, info = env.step(np.zeros(4))
    assert info["perceptions"] == 2
    env.close()


def test_zoom_survives_an_object_next_to_the_camera():
    """An object knocked right up to the camera gets an un-narrowed view, never an exception."""
    import numpy as np

    from openad_gym.envs.scene import Scene
    from openad_gym.envs.zoom import zoomed_capture
    from openad_gym.objects.registry import make_object

    obj = make_object("Mug", 0)
    scene = Scene(obj=obj)
    cam = scene.camera_id
    cam_pos = np.array(scene.data.cam_xpos[cam])
    frame = zoomed_capture(scene.model, scene.data, cam, cam_pos + np.array([0.0, 0.0, -0.01]), np.eye(3), obj, 32)
    assert frame.depth.shape == (32, 32)


def test_a_view_with_too_few_object_pixels_is_empty():
    """Fewer object pixels than the detector's minimum give an empty view, not a detector error."""
    import numpy as np

    from openad_gym.envs.affordance_view import MIN_VIEW_PIXELS, AffordancePerceiver, PerceptionFrame, PerceptionGoal
    from openad_gym.objects.registry import make_object
    from openad_gym.perception.camera import CameraIntrinsics, DepthFrame

    intr = CameraIntrinsics.from_fovy(8, 8, 45.0)
    depth = np.full((8, 8), 0.5, np.float32)
    geom = np.full((8, 8), -1, np.int32)
    geom.reshape(-1)[: MIN_VIEW_PIXELS - 1] = 7
    frame = DepthFrame(depth, geom, np.zeros(3), np.eye(3), intr)
    perceiver = AffordancePerceiver("oracle", None, "goal+none", 64)
    view = perceiver.perceive(PerceptionFrame(frame, np.array([7]), np.zeros(3), np.eye(3)),
                              PerceptionGoal("grasp", "grasp", make_object("Mug", 0)))
    assert not view.visible


class _CountingDetector:
    """Wraps a detector: counts predict() calls and the points each one scored."""

    def __init__(self, detector):
        self.inner, self.model, self.text_encoder = detector, detector.model, detector.text_encoder
        self.calls: list[int] = []

    def predict(self, points, labels):
        self.calls.append(len(points))
        return self.inner.predict(points, labels)


def test_reset_runs_the_detector_once_on_exactly_the_sampled_points(detector):
    """Rejected draws never reach the detector; the detector scores the one FPS sample."""
    counting = _CountingDetector(detector)
    env = gym.make("OpenADTouch-v0", detector=counting, num_points=128, obs_mode="pointcloud")
    net = detector.model.cfg.npoints
    for seed in range(4):
        counting.calls.clear()
        obs, info = env.reset(seed=seed)
        view = env.unwrapped.view
        expected = min(max(128, net), view.num_pixels) if view.num_pixels >= 128 else 128
        assert counting.calls == [expected]  # one call, on the sampled points
        assert view.scored and len(view.points) == 128 and obs["points"].shape == (128, 3)
        assert info["goal_observable"] == view.observable
    env.close()


def test_detector_and_oracle_draw_the_same_episodes(detector):
    det = gym.make("OpenADTouch-v0", detector=detector, num_points=128)
    ora = gym.make("OpenADTouch-v0", perception="oracle", num_points=128)
    for seed in (0, 5, 9):
        _, i1 = det.reset(seed=seed)
        _, i2 = ora.reset(seed=seed)
        assert (i1["category"], i1["goal"], i1["goal_observable"]) == (i2["category"], i2["goal"],
                                                                       i2["goal_observable"])
        np.testing.assert_array_equal(det.unwrapped.view.pixel_points, ora.unwrapped.view.pixel_points)
    det.close()
    ora.close()


def test_oracle_labels_each_pixel_once():
    """The oracle's scores are the visibility check's ground-truth labels (no second labelling)."""
    env = gym.make("OpenADTouch-v0", perception="oracle", num_points=256)
    env.reset(seed=3)
    view = env.unwrapped.view
    assert view.oracle and view.pixel_scores is view.truth_scores
    env.close()


def test_goal_scores_is_the_soft_labels_column():
    """goal_scores labels with the goal's regions only (normals only when they are needed): the same column."""
    from openad_gym.envs.success import goal_scores
    from openad_gym.objects.registry import make_object
    from openad_gym.vocabulary import AFFORDANCES

    rng = np.random.default_rng(0)
    for category in ("Mug", "Bottle", "Knife", "Microwave", "Laptop"):
        obj = make_object(category, 1)
        pts, nrm = obj.sample_surface(300, rng)
        pts = pts + rng.normal(size=pts.shape) * 0.002
        for aff in {r.affordance for r in obj.regions} | {"display"}:
            col = AFFORDANCES.index(aff)
            np.testing.assert_array_equal(goal_scores(obj, aff, pts), obj.soft_labels(pts, obj.normals_at(pts))[:, col])
            np.testing.assert_array_equal(goal_scores(obj, aff, pts, nrm), obj.soft_labels(pts, nrm)[:, col])


def test_the_network_sees_an_fps_sample_when_the_object_has_fewer_pixels_than_the_cloud(detector):
    """1024 < pixels < num_points: the detector's first net_points must cover the whole object, not
    the first image rows (the pixels come in raster order)."""
    from openad_gym.envs.affordance_view import AffordancePerceiver

    perceiver = AffordancePerceiver("detector", detector, "goal+none", num_points=2048)
    net = perceiver.net_points
    assert net == 512
    rows, cols = 30, 40  # 1200 pixels, raster order: row-major, y grows with the row
    yy, xx = np.meshgrid(np.arange(rows, dtype=float), np.arange(cols, dtype=float), indexing="ij")
    world = np.stack([xx.ravel(), yy.ravel(), np.zeros(rows * cols)], axis=1) * 0.001
    idx, resampled = perceiver._sample(world)
    assert resampled and len(idx) == 2048
    assert sorted(idx[: rows * cols]) == list(range(rows * cols))  # every pixel once before any repeat
    head_rows = world[idx[:net], 1] / 0.001
    assert head_rows.min() == 0 and head_rows.max() == rows - 1  # spans every row, not the top 13
    assert len(np.unique(idx[:net])) == net


@pytest.mark.parametrize("xy", [(0.52, 0.15), (0.7, -0.15), (0.62, 0.0)])
def test_zoom_turns_toward_an_object_anywhere_on_the_table(xy):
    """The zoomed frame is aimed at the object wherever it stands (the corners of the sampler's
    range included): it fills the frame's middle and is never cropped at the border; the scene
    camera's pose is left as it was."""
    import mujoco

    from openad_gym.envs.scene import Scene
    from openad_gym.envs.zoom import capture_object
    from openad_gym.objects.registry import make_object

    obj = make_object("Mug", 0)
    scene = Scene(obj=obj)
    scene.set_object(obj, xy, 0.0)
    mujoco.mj_forward(scene.model, scene.data)
    cam = scene.camera_id
    mat_before = scene.data.cam_xmat[cam].copy()
    fovy_before = float(scene.model.cam_fovy[cam])
    frame = capture_object(scene, obj, 48).depth
    on_obj = np.isin(frame.geom_id, scene.object_geom_ids)
    rows, cols = np.nonzero(on_obj)
    assert on_obj.sum() > 400
    assert rows.min() > 0 and cols.min() > 0 and rows.max() < 47 and cols.max() < 47  # not cropped
    assert abs(cols.mean() - 23.5) < 8 and abs(rows.mean() - 23.5) < 8  # aimed at the object
    np.testing.assert_array_equal(scene.data.cam_xmat[cam], mat_before)
    assert float(scene.model.cam_fovy[cam]) == fovy_before
