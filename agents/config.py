"""The arguments of one training run, cleanrl style: a dataclass, one docstring per field."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from hfv_gym.plants import DEFAULT_PLANT, PLANTS

#: Algorithms ``hfv-train`` knows, by rl-zoo3's names ("ppo_lstm" is sb3-contrib's RecurrentPPO).
ALGOS = ("ppo", "sac", "td3", "ppo_lstm")
ON_POLICY = ("ppo", "ppo_lstm")
#: Training environments are seeded from here (``TRAIN_SEED_BASE + 1000 * seed + i``), far from
#: the benchmark's seeds 0..N-1, its held-out seeds 1_000_000 + s and the evaluation seeds.
TRAIN_SEED_BASE = 5_000_000
#: Model selection (the best checkpoint of a run) sees only the validation set: episodes of
#: the training scenario itself (the training distribution, no benchmark scenario), on the
#: first ``eval_episodes`` seeds of VALIDATION_SEEDS, a block no suite uses (the benchmark runs
#: seeds 0..N-1 and its held-out scenario 1_000_000 + s; tests check the two never meet).
#: VALIDATION_SCENARIO is the default training scenario's.
VALIDATION_SCENARIO = "train"
#: First validation seed.
EVAL_SEED = 10_000
VALIDATION_SEEDS = range(EVAL_SEED, EVAL_SEED + 10_000)
#: Seeds of the final held-out evaluation written into metadata.json (never used for selection).
FINAL_EVAL_SEED = 20_000
#: The plant's part of a default run name (none for the linear plant, whose runs came first).
PLANT_TAGS = {"linear": "", "winged-cone": "wc"}


def validation_seeds(n_episodes: int) -> range:
    """The seeds of a validation of ``n_episodes`` episodes (ValueError beyond the block)."""
    if not 1 <= n_episodes <= len(VALIDATION_SEEDS):
        raise ValueError(
            f"a validation has 1 to {len(VALIDATION_SEEDS)} episodes, got {n_episodes}"
        )
    return VALIDATION_SEEDS[:n_episodes]


@dataclass
class TrainConfig:
    seed: int = 0
    """seed of torch, numpy and the training environments' episode streams"""
    algo: str = "ppo"
    """algorithm: ppo, sac, td3 or ppo_lstm (sb3-contrib's RecurrentPPO)"""
    timesteps: int | None = None
    """total environment steps (default: n_timesteps of the hyperparameter file)"""
    scenario: str = "train"
    """scenario the agent is trained on"""
    plant: str = DEFAULT_PLANT
    """plant of training, validation and final evaluation: linear (HFV-v1) or winged-cone
    (HFVWingedCone-v0)"""
    residual: str | None = None
    """name of a classical controller (baselines) the agent's action is added to, or None"""
    residual_scale: float = 0.2
    """the agent's action is multiplied by this before it is added to the controller's"""
    hyperparams: str | None = None
    """rl-zoo3 YAML file (default agents/zoo/<algo>.yml, <algo>_residual.yml for residual)"""
    n_envs: int | None = None
    """number of parallel environments (default: n_envs of the hyperparameter file)"""
    cpu_budget: float | None = None
    """stop once the run has used this many CPU seconds (training, validations and checkpoints
    counted, over every invocation of a resumed run), even before timesteps; None: no limit"""
    eval_scenario: str = "pitch-hybrid"
    """scenario of the final held-out evaluation (selection validates on the training scenario)"""
    eval_episodes: int = 16
    """episodes per evaluation (validation seeds 10000.. in training, seeds 20000.. at the end)"""
    eval_freq: int = 100_000
    """environment steps between validations, which choose the best model (0: none)"""
    checkpoint_freq: int = 100_000
    """most environment steps between checkpoints (at most a tenth of the run, whole rollouts)"""
    runs_dir: str = "runs"
    """folder of the run directories"""
    run_name: str | None = None
    """run directory name (default: <algo>[-residual-<controller>][_wc]_<scenario>_s<seed>, wc
    for the winged cone)"""
    progress_bar: bool = True
    """show a progress bar"""
    torch_threads: int = 1
    """torch threads (the machine is shared: keep 1)"""
    verbose: int = 1
    """stable-baselines3 verbosity"""

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"unknown algo {self.algo!r}; valid algos: {list(ALGOS)}")
        if self.plant not in PLANTS:
            raise ValueError(f"unknown plant {self.plant!r}; valid plants: {list(PLANTS)}")
        if self.timesteps is not None and self.timesteps < 1:
            raise ValueError(f"timesteps must be >= 1, got {self.timesteps}")
        if self.n_envs is not None and self.n_envs < 1:
            raise ValueError(f"n_envs must be >= 1, got {self.n_envs}")
        if not self.residual_scale > 0:
            raise ValueError(f"residual_scale must be > 0, got {self.residual_scale}")
        if not 1 <= self.eval_episodes <= len(VALIDATION_SEEDS):
            raise ValueError(
                f"eval_episodes must be in 1..{len(VALIDATION_SEEDS)}, got {self.eval_episodes}"
            )
        if self.cpu_budget is not None and not (0 < self.cpu_budget < float("inf")):
            raise ValueError(
                f"cpu_budget must be a positive number of seconds, got {self.cpu_budget}"
            )
        if self.checkpoint_freq < 1:
            raise ValueError(f"checkpoint_freq must be >= 1, got {self.checkpoint_freq}")

    @property
    def name(self) -> str:
        """The run's name: what was trained, on what, with which seed."""
        if self.run_name:
            return self.run_name
        what = self.algo if self.residual is None else f"{self.algo}-residual-{self.residual}"
        tag = PLANT_TAGS[self.plant]
        return f"{what}_{tag + '_' if tag else ''}{self.scenario}_s{self.seed}"

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def defaults(cls) -> dict:
        """Field name -> default: the value of a field a run's saved config predates."""
        return {f.name: f.default for f in dataclasses.fields(cls)}

    @classmethod
    def fields_help(cls) -> dict[str, str]:
        """Field name -> its docstring, for the command line's --help."""
        import ast
        import inspect

        tree = ast.parse(inspect.getsource(cls))
        body = tree.body[0].body
        out = {}
        for node, nxt in zip(body, body[1:]):
            if isinstance(node, ast.AnnAssign) and isinstance(nxt, ast.Expr):
                out[node.target.id] = nxt.value.value
        return out
