"""Evaluation episodes spread over Ray workers: ``openad-gym evaluate ... --ray [ADDRESS]``.

The episode plan, the per-episode records and the report files are the local path's
(:func:`openad_gym.agents.evaluate.evaluate`); only where the episodes run changes. Each worker is
a Ray actor that makes its env and loads its policy once per perception mode, then runs batches
of planned episodes (``seed + i``, the same goal and category as locally) and sends back their
:class:`~openad_gym.agents.report.EpisodeRecord` s; the driver puts them back in plan order, so
the records, and the JSON / CSV / PNG written from them, are the same as a local run's.

A policy folder or RLlib checkpoint is sent to the workers by value (packed once into Ray's
object store), so workers on other machines need no shared file system for it; other paths in
``--env-kwargs`` (a detector ``checkpoint``, a goal file's phrases are sent as goals) must exist
on every node. Ray is an optional extra (``pip install openad-gym[ray]``); this module imports it
only when a function here is called.
"""

from __future__ import annotations

import io
import math
import os
import socket
import sys
import tarfile
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from tqdm import tqdm

from openad_gym.agents.interrupt import Terminated
from openad_gym.agents.report import EpisodeRecord
from openad_gym.envs.goals import Goal
from openad_gym.envs.sampler import EpisodePlan

RAY_LOCAL = "local"
"""``--ray`` without an address: start Ray on this machine (or join ``$RAY_ADDRESS`` if set)."""

CONNECT_TIMEOUT_S = 5.0
"""How long to wait for a TCP answer from a Ray address before calling it unreachable."""

BATCHES_PER_WORKER = 4
"""Each worker gets about this many batches per perception mode (fewer, larger batches cost
less scheduling; more keep every worker busy to the end)."""


class InterruptedRayRun(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM) stopped a Ray evaluation; ``records`` are the episodes finished by then,
    in the local path's order (``evaluate`` writes them as a partial report)."""

    def __init__(self, records: list[EpisodeRecord]):
        super().__init__(f"interrupted after {len(records)} episodes")
        self.records = records


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise ImportError("--ray needs Ray: pip install 'openad-gym[ray]'") from None
    return ray


def split_address(address: str) -> tuple[str, int]:
    """``(host, port)`` of a Ray address ``HOST:PORT`` or ``ray://HOST:PORT``; ValueError naming it."""
    rest = address[len("ray://"):] if address.startswith("ray://") else address
    host, sep, port = rest.rpartition(":")
    host = host.strip("[]")  # [::1]:6379
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"bad Ray address {address!r}: expected HOST:PORT (e.g. 10.0.0.1:6379), "
                         f"ray://HOST:PORT, auto or local")
    return host, int(port)


def check_reachable(address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Raise ConnectionError naming ``address`` unless a gRPC server (as Ray's head is) answers there.

    Ray itself keeps waiting on an address that accepts connections but never answers; this
    check makes a wrong or unreachable ``--ray`` address fail within about ``timeout`` seconds.
    """
    host, port = split_address(address)
    hint = f"is `ray start --head --port={port}` running there, and is the port open from this machine?"
    start = time.monotonic()
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except OSError as err:
        raise ConnectionError(f"cannot reach the Ray cluster at {address!r} "
                              f"({host}:{port}: {err or type(err).__name__}); {hint}") from None
    try:
        import grpc  # Ray's head speaks gRPC; grpcio comes with tensorboard, a base dependency
    except ImportError:
        return
    target = f"[{host}]:{port}" if ":" in host else f"{host}:{port}"
    channel = grpc.insecure_channel(target)
    try:
        grpc.channel_ready_future(channel).result(timeout=max(0.5, timeout - (time.monotonic() - start)))
    except grpc.FutureTimeoutError:
        raise ConnectionError(f"cannot reach the Ray cluster at {address!r}: something accepts connections "
                              f"there but does not answer as Ray does (no gRPC reply within {timeout:g} s); "
                              f"{hint}") from None
    finally:
        channel.close()


def connect(address: str | None = RAY_LOCAL, num_cpus: int | None = None) -> bool:
    """Make sure this process is connected to Ray; return True if this call connected it.

    ``address``: ``local`` / ``None`` starts a Ray instance here (``num_cpus`` of them), or joins
    ``$RAY_ADDRESS`` when that is set; ``auto`` joins the cluster ``ray start`` runs on this
    machine; ``HOST:PORT`` or ``ray://HOST:PORT`` joins that cluster, after checking that the
    address answers (ConnectionError naming it, within :data:`CONNECT_TIMEOUT_S`). A process
    already connected (``ray.init`` called by the caller) is left as it is.
    """
    ray = _import_ray()
    if ray.is_initialized():
        return False
    if address in (None, "", RAY_LOCAL):
        address = os.environ.get("RAY_ADDRESS") or None
    if address not in (None, "auto"):
        check_reachable(address)
    try:
        if address is None:
            # "local": a new instance here, even where a `ray start` cluster left its address file
            ray.init(address="local", num_cpus=num_cpus, include_dashboard=False, log_to_driver=True)
        else:
            ray.init(address=address, log_to_driver=True)
    except ConnectionError as err:
        raise ConnectionError(f"cannot connect to the Ray cluster at {address!r}: {err}") from None
    return True


# --- shipping a policy folder to the workers -------------------------------------------------------

def pack_folder(path: Path) -> bytes:
    """The folder ``path`` as an in-memory tar archive (for Ray's object store)."""
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
        tar.add(str(path), arcname=path.name)
    return buf.getvalue()


def unpack_folder(blob: bytes, into: Path) -> Path:
    """Unpack :func:`pack_folder`'s archive under ``into``; return the folder it holds."""
    with tarfile.open(fileobj=io.BytesIO(blob), mode="r:gz") as tar:
        names = {m.name.split("/", 1)[0] for m in tar.getmembers()}
        tar.extractall(into, filter="data")
    if len(names) != 1:
        raise ValueError(f"a packed policy holds one folder, this one {sorted(names)}")
    return into / names.pop()


def policy_folder(spec: str) -> Path | None:
    """The folder to send to the workers for ``--policy spec`` (None for default/scripted/ground-truth/random)."""
    from openad_gym.agents.policies import POLICY_SPECS

    if spec in POLICY_SPECS:
        return None
    path = Path(spec)
    if path.is_file():
        path = path.parent  # a model.zip
    if not path.is_dir():
        raise FileNotFoundError(f"policy not found: {spec} (expected a policy folder, a model.zip "
                                f"or an RLlib checkpoint folder)")
    return path.resolve()


# --- the workers ----------------------------------------------------------------------------------

@dataclass
class WorkerSpec:
    """What every worker needs to make its envs and its policy."""

    env_id: str
    policy: str                        # --policy as given (records name the policy by it)
    seed: int
    kwargs: dict[str, dict[str, Any]]  # perception -> env keywords (as the local path makes them)
    policy_abs: str | None = None      # the policy path made absolute on the driver
    policy_blob: Any = None            # ray.ObjectRef of pack_folder(policy folder), or None
    driver_node: str = ""              # the driver's Ray node id: workers there use policy_abs
    policy_factory: Callable[[Any], Any] | None = None
    force: bool = False                # evaluate --force: run a policy on another env than its own


class EpisodeWorker:
    """One Ray actor: an env and a policy per perception mode, made on first use, then batches."""

    def __init__(self, spec: WorkerSpec):
        import torch

        torch.set_num_threads(1)
        self.spec = spec
        self._made: dict[str, tuple[Any, Any]] = {}
        self._policy_path: str | None = None
        self._tmp: tempfile.TemporaryDirectory | None = None

    def _policy_spec(self) -> str:
        """The policy path here: the driver's on the driver's node, else the copy Ray carried
        (a path on another node may be missing, or hold another policy)."""
        import ray

        s = self.spec
        if s.policy_abs is None:
            return s.policy
        if ray.get_runtime_context().get_node_id() == s.driver_node and Path(s.policy_abs).exists():
            return s.policy_abs
        if self._policy_path is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="openad_policy_")
            folder = unpack_folder(ray.get(s.policy_blob), Path(self._tmp.name))
            zipped = Path(s.policy_abs).suffix == ".zip"  # a model.zip spec: the file in the folder
            self._policy_path = str(folder / Path(s.policy_abs).name) if zipped else str(folder)
        return self._policy_path

    def _get(self, perception: str) -> tuple[Any, Any]:
        if perception not in self._made:
            from openad_gym.agents.envs import make_env
            from openad_gym.agents.policies import make_policy
            from openad_gym.agents.wrappers import RecoverEnvErrors

            s = self.spec
            env = RecoverEnvErrors(make_env(s.env_id, s.kwargs[perception]))
            if s.policy_factory is not None:
                policy = s.policy_factory(env)
            else:
                here = self._policy_spec()
                policy = make_policy(here, env, s.env_id, s.seed, force=s.force)
                if here != s.policy:  # name it as the local run would
                    policy.name = policy.name.replace(_folder_text(here), _folder_text(s.policy))
            self._made[perception] = (env, policy)
        return self._made[perception]

    def plan(self, perception: str, goals: list[Goal], episodes: int, seed: int) -> list[EpisodePlan]:
        """The evaluation plan for this perception mode, from this worker's env."""
        from openad_gym.agents.evaluate import env_categories, env_task_affordances, env_unreachable, plan_episodes

        env, _ = self._get(perception)
        return plan_episodes(goals, env_categories(env), episodes, seed, env_task_affordances(env),
                             env_unreachable(env))

    def run(self, perception: str, plans: list[EpisodePlan], video: int) -> list[tuple[EpisodeRecord, Any]]:
        """Run ``plans`` in order; episodes with ``index < video`` also return their recorder."""
        from openad_gym.agents.evaluate import run_episode

        env, policy = self._get(perception)
        out: list[tuple[EpisodeRecord, Any]] = []
        for plan in plans:
            recorder = None
            if plan.index < video:
                from openad_gym.agents.video import EpisodeRecorder

                recorder = EpisodeRecorder(render_fps=float(env.metadata.get("render_fps", 20)))
            rec = run_episode(env, policy, plan, perception, recorder.add if recorder else None)
            out.append((rec, recorder))
        return out

    def node(self) -> str:
        """The Ray node this worker runs on (for the run summary)."""
        import ray

        return ray.get_runtime_context().get_node_id()

    def close(self) -> None:
        """Close the envs (and remove an unpacked policy copy)."""
        for env, _ in self._made.values():
            env.close()
        self._made.clear()
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None


def _folder_text(spec: str) -> str:
    """How a policy name shows a policy path: its folder (that of a ``model.zip``)."""
    path = Path(spec)
    return str(path.parent if path.suffix == ".zip" else path)


def batches(plans: list[EpisodePlan], workers: int, per_worker: int = BATCHES_PER_WORKER) -> list[list[EpisodePlan]]:
    """``plans`` cut into consecutive batches, about ``per_worker`` per worker."""
    if not plans:
        return []
    size = max(1, math.ceil(len(plans) / (max(1, workers) * per_worker)))
    return [plans[i:i + size] for i in range(0, len(plans), size)]


def cluster_cpus() -> int:
    """CPUs the connected Ray cluster has in all (at least 1)."""
    ray = _import_ray()
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def run_on_ray(s: Any, goals: list[Goal], trained_kwargs: dict[str, Any],
               policy_factory: Callable[[Any], Any] | None = None,
               frames_dir: Path | None = None) -> list[EpisodeRecord]:
    """The records of evaluation ``s`` (an ``EvalSettings``), its episodes run on Ray workers.

    Connects to ``s.ray`` (see :func:`connect`; a Ray session this call started is shut down at
    the end), starts ``s.ray_workers`` actors of one CPU each (default and most: one per cluster
    CPU; at most one per batch), and returns the records in the local path's order (perception, then episode).
    Recordings (``s.video``) are made on the workers and written here into ``frames_dir`` (None: not kept).
    Ctrl-C / SIGTERM while the batches run raises :class:`InterruptedRayRun` with the finished
    batches' records (their recordings written too).
    """
    ray = _import_ray()
    started = connect(s.ray, num_cpus=getattr(s, "ray_workers", None))
    workers: list[Any] = []
    interrupted: InterruptedRayRun | None = None
    try:
        kwargs: dict[str, dict[str, Any]] = {}
        for perception in s.perceptions:
            kw = {**trained_kwargs, **s.env_kwargs, "perception": perception}
            if s.video > 0:
                kw["render_mode"] = "rgb_array"
            kwargs[perception] = kw
        folder = policy_folder(s.policy) if policy_factory is None else None
        blob = ray.put(pack_folder(folder)) if folder is not None else None
        absolute = str(Path(s.policy).resolve()) if folder is not None else None
        spec = WorkerSpec(s.env_id, s.policy, s.seed, kwargs, absolute, blob,
                          ray.get_runtime_context().get_node_id(), policy_factory, bool(getattr(s, "force", False)))
        cpus = cluster_cpus()
        wanted = getattr(s, "ray_workers", None) or cpus
        if wanted > cpus:  # a worker takes one CPU: more would wait for CPUs the cluster does not have
            print(f"warning: --ray-workers {wanted} is more than the cluster's {cpus} CPUs; using {cpus}",
                  file=sys.stderr)
            wanted = cpus
        actor_cls = ray.remote(num_cpus=1)(EpisodeWorker)
        first = actor_cls.remote(spec)
        plans = {p: ray.get(first.plan.remote(p, goals, s.episodes, s.seed)) for p in s.perceptions}
        todo = [(p, b) for p in s.perceptions for b in batches(plans[p], wanted)]
        workers = [first] + [actor_cls.remote(spec) for _ in range(min(wanted, len(todo)) - 1)]
        nodes = set(ray.get([w.node.remote() for w in workers]))
        print(f"Ray: {len(workers)} workers on {len(nodes)} node(s), {len(todo)} batches", file=sys.stderr)
        results: list[tuple[EpisodeRecord, Any]] = []
        try:
            _drain(ray, workers, todo, s.video, sum(len(v) for v in plans.values()),
                   desc=f"{s.env_id} {s.policy[:30]} on Ray ({len(workers)} workers)",
                   progress=s.progress_bar, results=results)
        except (KeyboardInterrupt, Terminated):
            interrupted = InterruptedRayRun([])  # keep the finished batches; the workers are stopped below
    finally:
        for w in workers:
            try:
                ray.get(w.close.remote(), timeout=CONNECT_TIMEOUT_S if interrupted else None)
            except Exception as err:  # noqa: BLE001 - a dead worker has nothing left to close
                print(f"warning: a Ray worker did not close cleanly: {err}", file=sys.stderr)
            ray.kill(w)
        if started:
            ray.shutdown()
    order = {p: i for i, p in enumerate(s.perceptions)}
    results.sort(key=lambda pair: (order[pair[0].perception], pair[0].episode))
    if s.video > 0 and frames_dir is not None:
        _save_videos(results, frames_dir)
    records = [rec for rec, _ in results]
    if interrupted is not None:
        interrupted.records = records
        raise interrupted
    return records


def _drain(ray: Any, workers: list[Any], todo: list[tuple[str, list[EpisodePlan]]], video: int,
           total: int, desc: str, progress: bool,
           results: list[tuple[EpisodeRecord, Any]]) -> list[tuple[EpisodeRecord, Any]]:
    """Keep every worker busy with the next batch until all are done; collect their results into
    ``results`` (as each batch comes back, so an interrupt keeps the finished ones)."""
    queue = list(reversed(todo))
    running: dict[Any, Any] = {}
    for w in workers:
        if queue:
            perception, plans = queue.pop()
            running[w.run.remote(perception, plans, video)] = w
    with tqdm(total=total, desc=desc, disable=not progress) as bar:
        while running:
            done, _ = ray.wait(list(running), num_returns=1)
            w = running.pop(done[0])
            batch = ray.get(done[0])
            results.extend(batch)
            bar.update(len(batch))
            if batch:
                bar.set_postfix(success=f"{sum(r.success for r, _ in results) / len(results):.2f}")
            if queue:
                perception, plans = queue.pop()
                running[w.run.remote(perception, plans, video)] = w
    return results


def _save_videos(results: list[tuple[EpisodeRecord, Any]], frames_dir: Path) -> None:
    """Write the workers' recordings as the local path does."""
    from openad_gym.agents.evaluate import save_recording

    for rec, recorder in results:
        if recorder is not None:
            save_recording(recorder, rec, frames_dir)
