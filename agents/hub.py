"""Policy folders to and from the layout ``huggingface_sb3`` pushes to the Hugging Face Hub.

``huggingface_sb3.package_to_hub`` (3.0) uploads a folder holding::

    <algo>-<env id>.zip   the SB3 model, named by huggingface_sb3's ModelName (``ppo-OpenADTouch-v0``)
    config.json           the model zip's ``data`` JSON plus ``system_info`` (SB3's system info)
    results.json          mean_reward, std_reward, is_deterministic, n_eval_episodes, eval_datetime
    vec_normalize.pkl     the VecNormalize statistics, when the policy was trained with them
    replay.mp4            a video of the agent
    README.md             the model card; its YAML header holds library_name, tags and model-index

:func:`export_hub` writes that folder from a policy folder (``agents/policy_io.py``) and an
evaluation report of ``openad-gym evaluate`` (no network: pushing is ``hf upload`` or
``huggingface_hub.upload_folder``, see docs/sharing.md). It adds ``policy.json`` (the env id
and keywords the policy needs) and our success rates in ``results.json`` and the model index.
A report of another env or another policy is refused (:func:`check_report`), and so is a policy
folder that lacks the ``vecnormalize.pkl`` its ``policy.json`` says it needs (on import too).
:func:`import_hub` turns such a folder, ours or any huggingface_sb3 one, back into a policy
folder that ``openad-gym evaluate --policy`` runs. ``huggingface_sb3`` itself is not needed (it
pins a ``huggingface_hub`` older than transformers takes).
"""

from __future__ import annotations

import datetime
import filecmp
import json
import re
import shutil
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from openad_gym.agents.policy_io import (META_FILE, MODEL_FILE, VECNORM_FILE, check_policy_folder, check_vecnormalize,
                                         read_meta, resolve_policy_dir)
from openad_gym.atomic import atomic_dir, write_json, write_text

HUB_VECNORM_FILE = "vec_normalize.pkl"
"""huggingface_sb3's name for the VecNormalize statistics (ours is ``vecnormalize.pkl``)."""
CONFIG_FILE = "config.json"
RESULTS_FILE = "results.json"
CARD_FILE = "README.md"
REPLAY_FILE = "replay.mp4"
POLICY_CARD_FILE = "card.md"
"""Where an imported policy folder keeps the Hub model card."""
REPO_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*/[A-Za-z0-9][A-Za-z0-9_.-]*$")
TAGS = ("deep-reinforcement-learning", "reinforcement-learning", "stable-baselines3", "openad-gym")


def environment_name(env_id: str) -> str:
    """The env id as huggingface_sb3 puts it in file names: ``/`` becomes ``-``, ``module:`` is dropped."""
    name = env_id.replace("/", "-")
    parts = name.split(":")
    if len(parts) > 2:
        raise ValueError(f"env id {env_id!r} has more than one ':'")
    return parts[-1]


def model_name(algo: str, env_id: str) -> str:
    """huggingface_sb3's model name, ``<algo>-<env name>`` (the zip is ``<model name>.zip``)."""
    return f"{algo}-{environment_name(env_id)}"


def check_repo_id(repo_id: str) -> str:
    """``repo_id`` if it reads ``owner/name``; a ValueError naming it otherwise."""
    if not isinstance(repo_id, str) or not REPO_ID.match(repo_id) or ".." in repo_id:
        raise ValueError(f"--repo-id must be 'owner/name' (letters, digits, '-', '_', '.'), got {repo_id!r}")
    return repo_id


@dataclass
class Scores:
    """What one evaluation report says about one perception mode."""

    goals: str
    perception: str
    n: int
    successes: int
    rate: float
    ci_low: float
    ci_high: float
    mean_return: float
    std_return: float
    mean_length: float
    report: str
    eval_datetime: str = ""

    def label(self) -> str:
        """e.g. ``train goals, detector perception``."""
        return f"{self.goals} goals, {self.perception} perception"


def read_report(folder: Path | str, policy: str = "") -> list[Scores]:
    """The overall scores per perception mode of an ``openad-gym evaluate --out`` folder.

    Returns and lengths come from the report's episodes (``summary.json``); ``policy`` picks one
    policy's episodes when the report holds several.
    """
    import numpy as np

    path = Path(folder) / "summary.json"
    if not path.is_file():
        raise FileNotFoundError(f"no evaluation report at {path} (write one with openad-gym evaluate --out DIR)")
    data = json.loads(path.read_text())
    episodes = data.get("episodes")
    if not episodes:
        raise ValueError(f"{path} lists no episodes")
    if data.get("partial"):
        raise ValueError(f"{path} is a partial report ({data.get('note', 'the run was interrupted')}); "
                         f"publish a complete one: run openad-gym evaluate to its end")
    goals = str(data.get("meta", {}).get("goals", "?"))
    stamp = datetime.datetime.fromtimestamp(path.stat().st_mtime, datetime.timezone.utc).isoformat()
    out = []
    for g in data.get("groups", []):
        if g.get("group") != "overall" or (policy and g.get("policy") != policy):
            continue
        rets = np.array([e["ret"] for e in episodes if e["perception"] == g["perception"]
                         and e.get("policy") == g.get("policy")], dtype=np.float64)
        if len(rets) != int(g["n"]):
            raise ValueError(f"{path}: {g['perception']} has {g['n']} episodes in its group but {len(rets)} listed")
        out.append(Scores(goals, str(g["perception"]), int(g["n"]), int(g["successes"]), float(g["rate"]),
                          float(g["ci_low"]), float(g["ci_high"]), float(rets.mean()), float(rets.std()),
                          float(g["mean_length"]), str(folder), stamp))
    if not out:
        raise ValueError(f"{path} has no overall group" + (f" for policy {policy!r}" if policy else ""))
    return out


def default_reports(policy_dir: Path) -> list[Path]:
    """The reports a policy folder carries (``eval/<goals>/summary.json``, as shipped policies do)."""
    return sorted(p.parent for p in (policy_dir / "eval").glob("*/summary.json"))


def same_policy(a: Path | str, b: Path | str) -> bool:
    """Whether two policy folders hold the same policy: one folder, or the same ``model.zip`` bytes
    (a copy, as ``openad-gym ship`` and ``import-hub`` make)."""
    a, b = Path(a), Path(b)
    if a.resolve() == b.resolve():
        return True
    za, zb = a / MODEL_FILE, b / MODEL_FILE
    return za.is_file() and zb.is_file() and filecmp.cmp(za, zb, shallow=False)


def check_report(folder: Path | str, policy_dir: Path, meta: dict[str, Any]) -> None:
    """Raise a ValueError unless the evaluation report ``folder`` is of the policy folder
    ``policy_dir`` (``meta``: its ``policy.json``), naming both envs or both policies otherwise.

    The report's ``summary.json`` names the env id and the ``--policy`` it ran. The env id must be
    the policy's. The policy is resolved: ``default`` is the shipped policy of the report's env, a
    path is that folder (from the current directory); it must be ``policy_dir`` or hold the same
    ``model.zip``. A path that is not here (a report made elsewhere) counts only when a policy
    folder carries the report (``<policy folder>/eval/<goals>/``, as shipped policies do) and that
    folder is this policy. The scripted, ground-truth and random baselines never are.
    """
    from openad_gym.agents.policies import BASELINE_SPECS, shipped_policy_dir

    folder = Path(folder)
    path = folder / "summary.json"
    if not path.is_file():
        raise FileNotFoundError(f"no evaluation report at {path} (write one with openad-gym evaluate --out DIR)")
    try:
        said = json.loads(path.read_text()).get("meta") or {}
    except json.JSONDecodeError as err:
        raise ValueError(f"evaluation report {path} is not valid JSON ({err})") from None
    env_id, spec = said.get("env_id"), said.get("policy")
    for key, value in (("env_id", env_id), ("policy", spec)):
        if not isinstance(value, str) or not value:
            raise ValueError(f"evaluation report {path} does not say which {'env' if key == 'env_id' else key} "
                             f"it evaluated (no meta.{key}); pass a report written by `openad-gym evaluate --out`")
    ours = f"{policy_dir} (trained on {meta['env_id']})"
    if env_id != meta["env_id"]:
        raise ValueError(f"evaluation report {folder} is of policy {spec!r} on {env_id}, not of {ours}: its scores "
                         f"are not this policy's; evaluate it with `openad-gym evaluate --env {meta['env_id']} "
                         f"--policy {policy_dir} --out DIR` and pass --report DIR")
    if spec in BASELINE_SPECS:
        named: Path | None = None
    else:
        try:
            named = resolve_policy_dir(shipped_policy_dir(env_id) if spec == "default" else Path(spec))
        except FileNotFoundError:
            named = None
            carrier = folder.resolve().parent.parent
            if folder.resolve().parent.name == "eval" and (carrier / MODEL_FILE).is_file():
                named = carrier  # a report the policy folder carries, made where it was evaluated
    if named is None or not same_policy(named, policy_dir):
        which = ("a baseline" if spec in BASELINE_SPECS else "not found here" if named is None
                 else f"{named}, another model.zip")
        raise ValueError(f"evaluation report {folder} is of policy {spec!r} ({which}) on {env_id}, not of "
                         f"{ours}: its scores are not this policy's; evaluate it with `openad-gym evaluate "
                         f"--env {env_id} --policy {policy_dir} --out DIR` and pass --report DIR")


@dataclass
class HubExport:
    """What :func:`export_hub` wrote."""

    out: Path
    repo_id: str
    model_name: str
    files: list[str]
    headline: Scores
    scores: list[Scores] = field(default_factory=list)


def _sb3_config(zip_path: Path) -> dict[str, Any]:
    """The model zip's ``data`` JSON with SB3's system info, as huggingface_sb3's config.json."""
    import stable_baselines3

    with zipfile.ZipFile(zip_path) as z:
        try:
            data = json.loads(z.read("data"))
        except KeyError:
            raise ValueError(f"{zip_path} has no 'data' entry: not a stable-baselines3 model zip") from None
    data["system_info"] = stable_baselines3.get_system_info(print_info=False)[0]
    return data


def _headline(scores: list[Scores]) -> Scores:
    """The scores shown as ``mean_reward``: the detector run on the training goals, else the first
    detector run, else the first run."""
    return next((s for s in scores if s.perception == "detector" and s.goals == "train"),
                next((s for s in scores if s.perception == "detector"), scores[0]))


def _card_metadata(algo: str, env_id: str, headline: Scores, scores: list[Scores]) -> dict[str, Any]:
    metrics: list[dict[str, Any]] = [{
        "type": "mean_reward", "name": "mean_reward", "verified": False,
        "value": f"{headline.mean_return:.2f} +/- {headline.std_return:.2f}",
    }]
    for s in scores:
        metrics.append({"type": "success_rate", "name": f"success rate ({s.label()})", "verified": False,
                        "value": round(100.0 * s.rate, 2)})
    return {
        "library_name": "stable-baselines3",
        "tags": [env_id, *TAGS],
        "model-index": [{
            "name": algo.upper(),
            "results": [{
                "task": {"type": "reinforcement-learning", "name": "reinforcement-learning"},
                "dataset": {"name": env_id, "type": env_id},
                "metrics": metrics,
            }],
        }],
    }


def _card(repo_id: str, name: str, meta: dict[str, Any], headline: Scores, scores: list[Scores],
          has_vecnorm: bool) -> str:
    import yaml

    algo, env_id = str(meta.get("algo", "ppo")), str(meta["env_id"])
    header = yaml.safe_dump(_card_metadata(algo, env_id, headline, scores), sort_keys=False)
    rows = "\n".join(f"| {s.goals} | {s.perception} | {s.n} | {100 * s.rate:.1f}% | [{100 * s.ci_low:.1f}, "
                     f"{100 * s.ci_high:.1f}] | {s.mean_return:.2f} +/- {s.std_return:.2f} |" for s in scores)
    command = (meta.get("card") or {}).get("command")
    vec = (f"`{HUB_VECNORM_FILE}` holds the observation normalisation: wrap the env in a frozen `VecNormalize` "
           "(`training = False`, `norm_reward = False`) before `predict`.\n" if has_vecnorm else "")
    return f"""---
{header}---

# {algo.upper()} agent on **{env_id}** (openad-gym)

A stable-baselines3 {algo.upper()} policy for `{env_id}` from openad-gym (open-vocabulary
affordance detection in MuJoCo robot-learning envs): the goal is a free-text phrase, and the
observation carries the goal region an affordance detector perceives. Env keywords it was trained with: `{json.dumps(meta.get('env_kwargs', {}))}`
(`policy.json`); timesteps: {meta.get('num_timesteps', '?')}.
{f'Training command: `{command}`.' if command else ''}

## Scores

Deterministic actions; success rates with 95% Wilson intervals; returns as mean +/- std.

| goals | perception | episodes | success | 95% CI | return |
|---|---|---|---|---|---|
{rows}

## Usage

```bash
hf download {repo_id} --local-dir {name}
openad-gym policy import-hub {name} policies/{name}
openad-gym evaluate --env {env_id} --policy policies/{name} --goals synonyms --episodes 100
```

With huggingface_sb3 alone: `load_from_hub("{repo_id}", "{name}.zip")`, then
`{algo.upper()}.load(path)`. {vec}
"""


def export_hub(policy_dir: Path | str, out: Path | str, repo_id: str, reports: list[Path | str] | None = None,
               overwrite: bool = False) -> HubExport:
    """Write ``out`` laid out as ``huggingface_sb3.package_to_hub`` pushes a model (see the module doc).

    ``reports`` are ``openad-gym evaluate --out`` folders of this policy (default: the policy
    folder's ``eval/*/``); the detector run on the training goals (else the first detector run)
    gives ``mean_reward``. A report's first
    ``videos/*.mp4`` becomes ``replay.mp4``.
    """
    check_repo_id(repo_id)
    src = resolve_policy_dir(policy_dir)
    if not (src / MODEL_FILE).is_file():
        raise ValueError(f"{src} has no {MODEL_FILE}: only stable-baselines3 policy folders can be exported "
                         f"to the huggingface_sb3 layout")
    meta = check_policy_folder(src)
    algo = str(meta.get("algo", "ppo")).lower()
    name = model_name(algo, str(meta["env_id"]))
    folders = [Path(r) for r in reports] if reports else default_reports(src)
    if not folders:
        raise FileNotFoundError(
            f"no evaluation report for {src}: run `openad-gym evaluate --env {meta['env_id']} --policy {src} "
            f"--out DIR` (add --video 1 for a replay) and pass --report DIR")
    for f in folders:
        check_report(f, src, meta)
    scores = [s for f in folders for s in read_report(f)]
    headline = _headline(scores)
    replay = next((v for f in folders for v in sorted((f / "videos").glob("*.mp4"))), None)
    out = Path(out)
    if out.exists() and not overwrite:
        raise FileExistsError(f"output folder {out} exists; pass --overwrite to replace it")
    has_vecnorm = (src / VECNORM_FILE).is_file()
    with atomic_dir(out, overwrite=overwrite) as tmp:
        shutil.copyfile(src / MODEL_FILE, tmp / f"{name}.zip")
        if has_vecnorm:
            shutil.copyfile(src / VECNORM_FILE, tmp / HUB_VECNORM_FILE)
        shutil.copyfile(src / META_FILE, tmp / META_FILE)
        write_json(tmp / CONFIG_FILE, _sb3_config(src / MODEL_FILE))
        write_json(tmp / RESULTS_FILE, {
            "mean_reward": headline.mean_return, "std_reward": headline.std_return, "is_deterministic": True,
            "n_eval_episodes": headline.n, "eval_datetime": headline.eval_datetime,
            "env_id": meta["env_id"], "headline": {"goals": headline.goals, "perception": headline.perception},
            "success_rates": [{k: v for k, v in vars(s).items() if k not in ("report", "eval_datetime")}
                              for s in scores],
        })
        if replay is not None:
            shutil.copyfile(replay, tmp / REPLAY_FILE)
        write_text(tmp / CARD_FILE, _card(repo_id, name, meta, headline, scores, has_vecnorm))
        for f in tmp.iterdir():
            f.chmod(0o644)
        files = sorted(p.name for p in tmp.iterdir())
    return HubExport(out, repo_id, name, files, headline, scores)


def _foreign_meta(folder: Path) -> tuple[dict[str, Any], Path]:
    """Algo and env id of a huggingface_sb3 folder without our policy.json, from its one model zip."""
    from openad_gym.agents.config import algo_class

    zips = sorted(folder.glob("*.zip"))
    if len(zips) != 1:
        raise ValueError(f"{folder} has no {META_FILE} and {len(zips)} model zips ({[z.name for z in zips]}); "
                         f"expected exactly one <algo>-<env id>.zip")
    algo, sep, env = zips[0].stem.partition("-")
    if not sep or not env:
        raise ValueError(f"cannot read the algorithm and env id from {zips[0].name} (expected <algo>-<env id>.zip)")
    try:
        algo_class(algo.lower())
    except ValueError as err:
        raise ValueError(f"{zips[0].name}: {err}") from None
    return {"env_id": env, "algo": algo.lower(), "env_kwargs": {}}, zips[0]


def import_hub(folder: Path | str, out: Path | str, overwrite: bool = False) -> Path:
    """Turn a huggingface_sb3 folder (e.g. what ``hf download`` fetched) into a policy folder.

    Ours carry ``policy.json`` (kept as it is; refused without ``vec_normalize.pkl`` when it says
    the policy normalised observations); for another folder the algorithm and env id are read
    from its ``<algo>-<env id>.zip`` and the env keywords are left to the env's defaults. The
    model card is kept as ``card.md``.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"no such folder: {folder}")
    if (folder / META_FILE).is_file():
        meta = read_meta(folder)
        check_vecnormalize(folder, meta, HUB_VECNORM_FILE,
                           fix="Download the whole Hub folder (hf download REPO --local-dir DIR)")
        zip_path = folder / f"{model_name(str(meta.get('algo', 'ppo')).lower(), str(meta['env_id']))}.zip"
        if not zip_path.is_file():
            raise FileNotFoundError(f"{folder} has {META_FILE} but no {zip_path.name}")
    else:
        meta, zip_path = _foreign_meta(folder)
    out = Path(out)
    if out.exists() and not overwrite:
        raise FileExistsError(f"output folder {out} exists; pass --overwrite to replace it")
    with atomic_dir(out, overwrite=overwrite) as tmp:
        shutil.copyfile(zip_path, tmp / MODEL_FILE)
        if (folder / HUB_VECNORM_FILE).is_file():
            shutil.copyfile(folder / HUB_VECNORM_FILE, tmp / VECNORM_FILE)
        if (folder / META_FILE).is_file():
            shutil.copyfile(folder / META_FILE, tmp / META_FILE)
        else:
            write_json(tmp / META_FILE, meta)
        if (folder / CARD_FILE).is_file():
            shutil.copyfile(folder / CARD_FILE, tmp / POLICY_CARD_FILE)
        for f in tmp.iterdir():
            f.chmod(0o644)
    return out


def add_commands(sub: Any) -> Any:
    """Add ``policy export-hub`` and ``policy import-hub`` to the top-level parser; returns the
    ``policy`` group's subparsers (``policy card`` is added there, agents/tables.py)."""
    group = sub.add_parser("policy", help="share policy folders: to and from the Hugging Face Hub layout")
    actions = group.add_subparsers(dest="policy_command", metavar="ACTION", required=True)
    e = actions.add_parser("export-hub", help="a policy folder -> a folder laid out as huggingface_sb3 pushes it")
    e.add_argument("policy", type=Path, help="policy folder (model.zip, policy.json, vecnormalize.pkl)")
    e.add_argument("out", type=Path, help="folder to write (must not exist unless --overwrite)")
    e.add_argument("--repo-id", required=True, help="the Hub repo it is meant for, owner/name")
    e.add_argument("--report", type=Path, action="append", default=None,
                   help="an `openad-gym evaluate --out` folder of this policy (repeatable; default: POLICY/eval/*)")
    e.add_argument("--overwrite", action="store_true")
    e.set_defaults(func=_export)
    i = actions.add_parser("import-hub", help="a huggingface_sb3 folder -> a policy folder evaluate runs")
    i.add_argument("folder", type=Path, help="the downloaded Hub folder")
    i.add_argument("out", type=Path, help="policy folder to write")
    i.add_argument("--overwrite", action="store_true")
    i.set_defaults(func=_import)
    return actions


def _export(args: Any) -> int:
    res = export_hub(args.policy, args.out, args.repo_id, args.report, overwrite=args.overwrite)
    h = res.headline
    print(f"wrote {res.out} for {res.repo_id}: {', '.join(res.files)}; mean_reward {h.mean_return:.2f} +/- "
          f"{h.std_return:.2f} ({h.label()}, {h.n} episodes). Push it with: "
          f"hf upload {res.repo_id} {res.out} .")
    return 0


def _import(args: Any) -> int:
    out = import_hub(args.folder, args.out, overwrite=args.overwrite)
    meta = read_meta(out)
    print(f"wrote policy folder {out} ({meta.get('algo')} on {meta.get('env_id')}); run it with: "
          f"openad-gym evaluate --env {meta.get('env_id')} --policy {out}")
    return 0
