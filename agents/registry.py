"""Shipped agents by name: ``list_agents()`` and ``load_agent(name_or_path)``.

A shipped agent is a folder ``agents/trained/<name>/`` with ``model.zip``, ``vecnormalize.pkl``
(if the run normalized observations), ``metadata.json`` (how it was made, see
:mod:`agents.train`) and ``manifest.json`` (its files, their checksums and the facts they agree
on, see :mod:`agents.manifest`). ``load_agent`` accepts such a name or the path of any folder laid
out the same way, checks it against its manifest, and returns a policy with
``predict(obs, state, episode_start, deterministic)`` that applies the saved normalization (and,
for a residual agent, the classical controller).
"""

from __future__ import annotations

import pickle
from pathlib import Path

from hfv_gym.observation import OBSERVATION_LABELS, OBSERVATION_V0_LABELS

#: What each observation version observes (HFV-v0: 17 entries; HFV-v1: 18).
OBSERVATION_VERSIONS = {0: OBSERVATION_V0_LABELS, 1: OBSERVATION_LABELS}


def observation_version(labels, label: str) -> int:
    """The observation version whose labels are ``labels``; ValueError naming the agent."""
    for version, known in OBSERVATION_VERSIONS.items():
        if list(labels) == list(known):
            return version
    raise ValueError(
        f"agent {label!r} was made for another observation space (labels {list(labels)}); "
        f"this hfv_gym observes HFV-v1 {list(OBSERVATION_LABELS)} or HFV-v0 (its first "
        f"{len(OBSERVATION_V0_LABELS)})"
    )

TRAINED_DIR = Path(__file__).parent / "trained"


def list_agents() -> list[str]:
    """Names of the shipped agents: folders of ``agents/trained`` holding any part of an agent.

    A folder with a part missing is listed, so that loading it names what is missing; hidden
    folders (``hfv-train ship`` assembles an agent in one) are not.
    """
    from agents.manifest import MANIFEST, ROLES

    if not TRAINED_DIR.is_dir():
        return []
    parts = (MANIFEST, *ROLES)
    return sorted(
        p.name
        for p in TRAINED_DIR.iterdir()
        if not p.name.startswith(".") and any((p / part).is_file() for part in parts)
    )


def load_agent(name_or_path: str | Path, label: str | None = None):
    """The agent ``name_or_path`` (a name of :func:`list_agents` or a folder) as a policy.

    The folder is checked against its manifest first (:func:`agents.manifest.check_agent`):
    a missing, swapped or inconsistent part raises FileNotFoundError or ValueError naming it.
    """
    from agents.manifest import MODEL, NORMALIZER, check_agent

    folder = _agent_folder(name_or_path)
    metadata = check_agent(folder)
    return _policy(
        folder / MODEL,
        folder / NORMALIZER if metadata["normalize"] is not None else None,
        metadata,
        label or Path(folder).name,
    )


def agent_observation_version(name_or_path: str | Path) -> int:
    """The observation version a shipped agent observes, from its metadata (no model loaded)."""
    import json

    folder = _agent_folder(name_or_path)
    try:
        labels = json.loads((folder / "metadata.json").read_text())["observation_labels"]
    except (OSError, ValueError, KeyError) as err:
        raise ValueError(f"{folder / 'metadata.json'}: no readable observation_labels ({err})")
    return observation_version(labels, str(name_or_path))


def agent_plant(name_or_path: str | Path) -> str:
    """The plant a shipped agent was trained on (:mod:`hfv_gym.plants`), from its metadata
    (no model loaded); agents made before the plant was recorded are the linear plant's."""
    from agents.manifest import read_json_object
    from hfv_gym.plants import DEFAULT_PLANT, plant_env_id

    folder = _agent_folder(name_or_path)
    plant = read_json_object(folder / "metadata.json").get("plant", DEFAULT_PLANT)
    try:
        plant_env_id(plant)
    except ValueError as err:
        raise ValueError(f"{folder / 'metadata.json'}: {err}") from err
    return plant


def load_run_policy(run_dir: Path, which: str | int, config):
    """The ``best`` or ``final`` model of a run directory, or (an integer) the model its
    validation at that many steps evaluated, as a policy (FileNotFoundError)."""
    from agents.callbacks import snapshot_folder

    run_dir = Path(run_dir)
    if which == "best":
        model, normalizer = (
            run_dir / "best" / "best_model.zip",
            run_dir / "best" / "vecnormalize.pkl",
        )
    elif which == "final":
        model, normalizer = run_dir / "final_model.zip", run_dir / "final_vecnormalize.pkl"
    elif isinstance(which, int) and not isinstance(which, bool):
        folder = snapshot_folder(run_dir, which)
        model, normalizer = folder / "model.zip", folder / "vecnormalize.pkl"
    else:
        raise ValueError(f"which must be 'best', 'final' or a validation's steps, got {which!r}")
    if not model.exists():
        raise FileNotFoundError(model)
    metadata = {
        "algo": config.algo,
        "residual": config.residual,
        "residual_scale": config.residual_scale,
        "observation_labels": None,  # the model's own, below
        "scenario": config.scenario,
        "plant": config.plant,
    }
    return _policy(
        model, normalizer if normalizer.exists() else None, metadata, f"{config.name}:{which}"
    )


def _agent_folder(name_or_path) -> Path:
    name = str(name_or_path)
    if name in list_agents():
        return TRAINED_DIR / name
    path = Path(name)
    if path.is_dir():
        return path
    raise ValueError(
        f"unknown agent {name!r}: not a shipped agent nor a folder; shipped agents: {list_agents()}"
    )


def _policy(model_path: Path, normalizer_path: Path | None, metadata: dict, label: str):
    from agents.algos import algo_class

    algo = metadata.get("algo")
    if metadata.get("observation_labels") is not None:  # refused before the model is read
        observation_version(metadata["observation_labels"], label)
    try:
        cls = algo_class(algo)
    except ValueError as e:
        raise ValueError(f"agent {label!r}: unknown algo {algo!r} in its metadata") from e
    try:
        model = cls.load(
            model_path,
            device="cpu",
            custom_objects={"learning_rate": 0.0, "lr_schedule": lambda _: 0.0},
        )
    except Exception as e:  # a damaged zip fails in many ways (BadZipFile, AssertionError, ...)
        raise ValueError(
            f"{model_path} is not a readable stable-baselines3 {algo} model: {e}"
        ) from e
    labels = metadata.get("observation_labels")
    if labels is None:  # a run's model: its own width says which version it observes
        labels = OBSERVATION_LABELS[: model.observation_space.shape[0]]
    version = observation_version(labels, label)
    width = len(OBSERVATION_VERSIONS[version])
    if tuple(model.observation_space.shape) != (width,):
        raise ValueError(
            f"agent {label!r} was made for another observation space: shape "
            f"{model.observation_space.shape}, its metadata says HFV-v{version} ({width},)"
        )
    normalizer = None
    if normalizer_path is not None:
        try:
            with open(normalizer_path, "rb") as f:
                normalizer = pickle.load(f)
        except Exception as e:
            raise ValueError(f"{normalizer_path} is not a readable VecNormalize file: {e}") from e
        if tuple(normalizer.observation_space.shape) != (width,):
            raise ValueError(
                f"{normalizer_path} normalizes another observation space: shape "
                f"{normalizer.observation_space.shape}"
            )
    scenario = metadata.get("scenario") or (metadata.get("config") or {}).get("scenario", "train")
    plant = metadata.get("plant") or "linear"
    return make_policy(model, normalizer, metadata.get("residual"),
                       metadata.get("residual_scale"), label, version, scenario,
                       plant)  # fmt: skip


def make_policy(model, normalizer, residual: str | None, residual_scale: float | None, label: str,
                version: int = 1, scenario: str = "train", plant: str = "linear"):  # fmt: skip
    """A model and its normalization as a deployable policy of observation ``version``; inside
    a residual if ``residual``, its controller built on the design model of ``scenario`` on
    ``plant`` (the training scenario's and plant's, as in training)."""
    from agents.policy import LearnedPolicy
    from agents.residual import ResidualPolicy, make_controller

    policy = LearnedPolicy(model, normalizer, label=label, observation_version=version)
    if not residual:
        return policy
    controller = make_controller(residual, design_model(scenario, version, plant))
    return ResidualPolicy(policy, controller, scale=float(residual_scale), label=label)


def design_model(scenario: str = "train", version: int = 1, plant: str = "linear"):
    """The nominal design model classical controllers are built on (as in training): the
    linear plant's, or the winged cone's (the linear preset of its trim; HFV-v1 only)."""
    from hfv_gym.plants import make_vector_env

    kwargs = {"observation_version": version} if plant == "linear" else {}
    return make_vector_env(plant, num_envs=1, scenario=scenario, **kwargs).design_model()
