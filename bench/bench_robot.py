"""Benchmark of the robot and scene layer, one process.

Prints control steps per second (one IK compute + the physics substeps of a 20 Hz control step,
with a moving target and a grasped-size box on the table), the parts of that cost, the scene
rebuild time of ``Scene.set_object`` and the depth capture time of each camera back-end.

    MUJOCO_GL=egl .venv/bin/python bench/bench_robot.py [--steps 2000]
"""

from __future__ import annotations

import argparse
import os
import time
import warnings

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

from openad_gym.envs.scene import Scene  # noqa: E402
from openad_gym.objects.base import ObjectInstance, Part  # noqa: E402


def box_object() -> ObjectInstance:
    return ObjectInstance("Bottle", {}, (Part("body", "box", (0.025, 0.025, 0.05), (0.0, 0.0, 0.05)),), ())


CPU_TIME: dict[str, float] = {}


def timed(fn, n: int, label: str = "") -> float:
    """Wall seconds per call of ``fn`` over ``n`` calls (after a short warm-up).

    The process CPU seconds per call go to ``CPU_TIME[label]``: on a box shared with other jobs
    the wall figure includes waiting for a core, the CPU figure does not.
    """
    for _ in range(min(20, n)):
        fn()
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n):
        fn()
    CPU_TIME[label] = (time.process_time() - c0) / n
    return (time.perf_counter() - t0) / n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="control steps to time")
    args = parser.parse_args()

    scene = Scene(obj=box_object(), pos=(0.6, 0.0))
    ik = scene.make_controller()
    rng = np.random.default_rng(0)
    k = [0]

    def control_step() -> None:
        k[0] += 1
        if k[0] % 10 == 0:  # a new target every half second, as a policy would move the tool
            ik.set_target(rng.uniform([0.45, -0.25, 0.08], [0.75, 0.25, 0.35]), yaw=float(rng.uniform(-1, 1)))
        scene.step(ik.compute(scene.data))

    t_control = timed(control_step, args.steps, "control")
    t_ik = timed(lambda: ik.compute(scene.data), args.steps)
    t_physics = timed(scene.step, args.steps)
    print(f"control step (IK x{ik.config.iterations} + {scene.config.n_substeps} x {scene.config.timestep * 1e3:.0f} ms physics): "
          f"{1.0 / t_control:,.0f} steps/s wall ({t_control * 1e3:.3f} ms), "
          f"{1.0 / CPU_TIME['control']:,.0f} steps/s of process CPU time")
    print(f"  IK compute alone: {t_ik * 1e3:.3f} ms; physics alone: {t_physics * 1e3:.3f} ms "
          f"({t_physics / scene.config.n_substeps * 1e6:.1f} us per mj_step); IK failures {ik.n_failures}")

    objects = [box_object()]
    try:
        from openad_gym.objects.registry import make_object

        objects += [make_object(c, rng=s) for s, c in enumerate(("Mug", "Chair", "Knife", "Bottle"))]
    except ImportError as err:
        print(f"  (object registry not importable: {err}; rebuild timed with boxes)")
    times = []
    for i in range(40):
        scene.set_object(objects[i % len(objects)], pos=(0.6, 0.0), yaw=0.1 * i)
        times.append(scene.last_rebuild_ms)
    print(f"scene rebuild (set_object): median {np.median(times):.2f} ms, max {np.max(times):.2f} ms "
          f"over {len(times)} swaps of {len(objects)} objects")

    try:
        from openad_gym.perception.camera import make_depth_camera
    except ImportError as err:
        print(f"depth capture: perception layer not importable ({err})")
        return
    w, h = scene.config.camera_resolution
    for backend in ("raycast", "gl"):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                cam = make_depth_camera(scene.model, scene.camera_name, w, h, backend=backend)
        except RuntimeError as err:
            print(f"depth capture {backend}: unavailable ({str(err).splitlines()[0]})")
            continue
        t = timed(lambda: cam.capture(scene.data), 200)
        print(f"depth capture {backend} {w}x{h}: {t * 1e3:.2f} ms")
        cam.close()


if __name__ == "__main__":
    main()
