"""Training configuration (one flat dataclass, every field a command-line knob) and presets.

Presets follow the paper (section 3, "Training Pipeline"): PPO, learning rate 3e-5, discount
rate 0.995 per second, 2 x 2048 MLPs, 15-orbit episodes, target rate drawn U[100, 1000] per
hour per episode, the reward of a step discounted by ``gamma ** dt`` (eqs. 5-7 with the Dirac
reward at the end of the step, the default ``reward_at_end=True``; BSK-RL's time-discounted learner
discounts the reward the same way), "all other parameters the RLlib defaults" (RLlib PPO: lambda 1.0,
clip 0.3, 30 SGD epochs of minibatch 128, advantages standardized,
value loss coefficient 1.0 with the squared error clipped at 10, entropy 0, KL penalty 0.2
adapted towards 0.01, no gradient clip). The batch is the paper's: "100 samples per thread" on its 32
threads, 3,200 env steps per iteration (RLlib's own default, 4,000, is not what the paper ran); here
2 worker processes collect the 3,200 (1,600 each). RLlib standardizes advantages over the whole
batch; ``normalize_advantage`` here does it per minibatch.

``smoke`` and ``toy`` are small presets for 2 cores (``smoke``: real env; ``toy``: the toy env).
``smoke`` was tuned on the real env (docs/training.md, ``bench/rl_smoke_study.py``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields
from typing import Any

from ..checks import Limits

__all__ = ["PPOConfig", "PRESETS", "FIELD_LIMITS", "ENV_FIELDS", "make_config", "config_to_dict",
           "config_from_dict", "base_env_options", "env_mixture"]


def _f(default: Any, help: str, **kw: Any):
    if isinstance(default, (dict, list)):
        return field(default_factory=lambda d=default: type(d)(d), metadata={"help": help, **kw})
    return field(default=default, metadata={"help": help, **kw})


@dataclass
class PPOConfig:
    # environment
    env: str = _f("toy", "environment: 'toy' (tipcue.rl.toy) or 'tipcue' (tipcue.parallel_env)")
    constellation: str = _f("ring", "tipcue env: 'ring' or 'string'")
    n_satellites: int = _f(3, "number of satellites (toy: number of agents)")
    target_rate_per_hour: float | None = _f(None, "tipcue env: targets/hour; none = U[100, 1000] per episode")
    comm: str = _f("free", "tipcue env: communication 'free' | 'none' | 'range'")
    episode_orbits: float = _f(15.0, "tipcue env: episode length in orbits")
    n_obs_targets: int = _f(32, "tipcue env: upcoming targets in the observation (N)")
    env_options: dict = _f({}, "extra env config fields, KEY=VALUE (repeatable)")
    env_mixture: str | None = _f(
        None, "tipcue env: draw every episode's configuration from this mixture, e.g. 'constellation=ring,string "
        "n_satellites=1-36 rate=100-1000 comm=free,none' (VALUE:WEIGHT weighs a value; a key left out takes the "
        "flag's value; tipcue.rl.mixture); none = the one configuration of the flags above"
    )
    mixture_advantage_norm: bool = _f(
        True, "with --env-mixture: standardize each batch's advantages per configuration, so that every "
        "configuration's decisions weigh alike in the policy gradient whatever its reward scale"
    )
    max_agents: int | None = _f(None, "with --env-mixture: the agent rows every env is padded to; none = the "
                                "mixture's largest n_satellites")
    mixture_weighting: str = _f(
        "satellite", "with --env-mixture: draw a configuration with probability proportional to its weight "
        "('episode') or to its weight / n_satellites ('satellite': each configuration gets the same "
        "satellite-episodes, about the same decisions)"
    )
    # collection
    workers: int = _f(0, "collector processes (MultiSyncCollector); 0 = collect in the main process")
    envs_per_worker: int = _f(1, "envs each collector steps together, one policy forward for all "
                              "(tipcue.rl.adapter.VectorAsyncMultiAgentEnv); 1 = one env")
    backend: str = _f("local", "'local' (this machine) or 'ray' (TorchRL RayCollector)")
    ray_address: str | None = _f(None, "ray: cluster address (e.g. 'auto' or 'ray://host:10001'); none = local Ray")
    ray_collectors: int = _f(2, "ray: number of remote collectors")
    ray_cpus_per_collector: float = _f(1.0, "ray: CPUs reserved per remote collector")
    ray_memory_gb: float = _f(2.0, "ray: memory reserved per remote collector (GiB)")
    frames_per_batch: int = _f(1024, "env steps per batch, all workers together")
    total_frames: int = _f(40_000, "env steps to collect in the whole run")
    # model
    hidden: tuple = _f((64, 64), "policy MLP hidden sizes, e.g. 2048,2048")
    value_hidden: tuple | None = _f(None, "value MLP hidden sizes; none = same as --hidden")
    activation: str = _f("tanh", "tanh | relu | elu | silu")
    policy_arch: str = _f("mlp", "policy network: 'mlp' (the paper's) or 'slots' (one scorer shared by the target "
                          "slots, tipcue env only; tipcue.rl.models)")
    init_from: str | None = _f(None, "start from this checkpoint's network weights (e.g. train/bc.py's), or a shipped "
                               "policy's (tipcue/policies/trained/NAME.pt: the policy net only), fresh optimizer")
    # PPO with semi-MDP GAE
    lr: float = _f(1e-3, "Adam learning rate")
    lr_final: float | None = _f(
        None, "decay the learning rate linearly with the env steps collected, from --lr to this at "
        "--total-frames (tipcue.rl.learner.learning_rate); none = --lr throughout"
    )
    adam_eps: float = _f(1e-5, "Adam epsilon")
    gamma: float = _f(0.95, "discount rate per simulated second")
    lmbda: float = _f(0.95, "GAE lambda (per decision)")
    reward_at_end: bool = _f(True, "discount R_k by gamma**dt_k (paper eq. 7, Dirac reward at the step end; BSK-RL)")
    clip_eps: float = _f(0.2, "PPO ratio clip")
    epochs: int = _f(4, "SGD epochs per batch")
    minibatch_size: int = _f(256, "decisions per minibatch")
    vf_coef: float = _f(0.5, "value loss coefficient")
    vf_loss_clip: float | None = _f(None, "clamp each squared value error at this (RLlib vf_clip_param)")
    ent_coef: float = _f(0.0, "entropy bonus coefficient")
    reward_sharing: float = _f(
        0.0, "train on (1 - x) r_i + x mean_j r_j: each satellite's reward mixed with the constellation's "
        "mean per step (0 = its own, the paper; the env's rewards and the logged episode totals are unchanged)"
    )
    kl_coef: float = _f(0.0, "initial KL penalty coefficient (0 = off)")
    kl_target: float = _f(0.01, "KL target for the adaptive KL coefficient")
    target_kl_stop: float | None = _f(None, "stop the epochs of a batch when approx KL exceeds 1.5 x this")
    max_grad_norm: float | None = _f(0.5, "gradient norm clip (none = off)")
    value_warmup_updates: int = _f(0, "train only the value net for the first N updates (the policy frozen): for "
                                   "--init-from a policy without its value net (a shipped one)")
    normalize_advantage: bool = _f(True, "normalize advantages per minibatch")
    # run
    seed: int = _f(0, "seed (model init, env episodes, policy sampling)")
    threads: int = _f(2, "torch threads of the training process (PPO updates)")
    collect_threads: int = _f(1, "torch threads while collecting in the main process (workers=0)")
    run_dir: str | None = _f(None, "output folder (logs, checkpoints, plots); none = runs/<preset>-<time>")
    loggers: str = _f("csv,tensorboard", "comma list of csv | tensorboard")
    checkpoint_every: int = _f(5, "checkpoint every N batches (0 = only at the end)")
    keep_checkpoints: bool = _f(False, "also keep every checkpoint as checkpoints/ckpt_<batch>.pt")
    save_env_state: bool = _f(
        True, "checkpoints hold the collector envs' whole state, so a resumed run continues the same "
        "episodes exactly (False: it starts fresh episodes)"
    )
    progress: bool = _f(True, "tqdm progress bar")
    plot: bool = _f(True, "write learning_curve.png at the end")
    eval_episodes: int = _f(0, "evaluate the final policy (argmax) vs random on this many episodes")
    preset: str = _f("custom", "preset name (informational; set by --preset)")


_INT_0, _INT_1, _POSITIVE, _UNIT = Limits(0, integer=True), Limits(1, integer=True), Limits(0.0, low_open=True), Limits(0.0, 1.0)
#: The allowed ranges of PPOConfig's numeric fields (a None of an optional field is always allowed);
#: :func:`config_from_dict` checks them and train/ppo.py's flags state them.
FIELD_LIMITS: dict[str, Limits] = {
    "workers": _INT_0,
    "envs_per_worker": _INT_1,
    "ray_collectors": _INT_1,
    "ray_cpus_per_collector": _POSITIVE,
    "ray_memory_gb": _POSITIVE,
    "frames_per_batch": _INT_1,
    "total_frames": _INT_1,
    "lr": _POSITIVE,
    "lr_final": _POSITIVE,
    "adam_eps": _POSITIVE,
    "gamma": Limits(0.0, 1.0, low_open=True),
    "lmbda": _UNIT,
    "clip_eps": _POSITIVE,
    "epochs": _INT_1,
    "minibatch_size": Limits(2, integer=True),
    "vf_loss_clip": _POSITIVE,
    "reward_sharing": _UNIT,
    "kl_coef": Limits(0.0),
    "kl_target": _POSITIVE,
    "target_kl_stop": _POSITIVE,
    "max_grad_norm": _POSITIVE,
    "seed": _INT_0,
    "threads": _INT_1,
    "collect_threads": _INT_1,
    "checkpoint_every": _INT_0,
    "eval_episodes": _INT_0,
    "max_agents": Limits(1, 10000, integer=True),
    "value_warmup_updates": _INT_0,
}
#: The fields that are the tipcue env's own (EnvConfig checks them: tipcue.env.config.FIELD_LIMITS).
ENV_FIELDS = ("n_satellites", "target_rate_per_hour", "episode_orbits", "n_obs_targets")

_PAPER = dict(
    env="tipcue",
    target_rate_per_hour=None,
    comm="free",
    episode_orbits=15.0,
    n_obs_targets=32,
    hidden=(2048, 2048),
    lr=3e-5,
    gamma=0.995,
    lmbda=1.0,
    reward_at_end=True,
    clip_eps=0.3,
    epochs=30,
    minibatch_size=128,
    vf_coef=1.0,
    vf_loss_clip=10.0,
    ent_coef=0.0,
    kl_coef=0.2,
    kl_target=0.01,
    max_grad_norm=None,
    normalize_advantage=True,
    frames_per_batch=3200,  # the paper: 100 samples per thread x 32 threads
    total_frames=3_500_000,
    workers=2,
    checkpoint_every=10,
)

PRESETS: dict[str, dict[str, Any]] = {
    "ring6": {**_PAPER, "constellation": "ring", "n_satellites": 6},
    "ring12": {**_PAPER, "constellation": "ring", "n_satellites": 12},
    "string3": {**_PAPER, "constellation": "string", "n_satellites": 3},
    "string6": {**_PAPER, "constellation": "string", "n_satellites": 6},
    # Real env, sized for 2 cores: learns in minutes (docs/training.md: 94 % of the greedy
    # heuristic's reward, 3.7x random, after 586 s). Ring-6, a fixed rate, 2-orbit episodes,
    # 2 x 256 networks; the reward discounted to the end of the action (reward_at_end, as the
    # paper: without it the policy stalls at 60 % of greedy, since a target hours away then pays
    # as much as one imaged now); 2048-step batches (about 2,300 decisions, one update per 5 s).
    "smoke": dict(
        env="tipcue",
        constellation="ring",
        n_satellites=6,
        target_rate_per_hour=500.0,
        comm="free",
        episode_orbits=2.0,
        n_obs_targets=32,
        hidden=(256, 256),
        lr=3e-4,
        gamma=0.995,
        lmbda=0.95,
        reward_at_end=True,
        clip_eps=0.2,
        epochs=8,
        minibatch_size=512,
        frames_per_batch=2048,
        total_frames=250_000,
        workers=2,
        envs_per_worker=4,  # one policy forward per 4 env steps (bench/rl_collect_throughput.py)
        checkpoint_every=10,
        eval_episodes=10,
    ),
    # Toy env (tipcue.rl.toy): learns in well under a minute.
    "toy": dict(
        env="toy",
        n_satellites=3,
        hidden=(64, 64),
        lr=1e-3,
        gamma=0.95,
        lmbda=0.95,
        reward_at_end=False,  # the toy's rewards are per step: tuned undiscounted
        epochs=4,
        minibatch_size=256,
        frames_per_batch=1024,
        total_frames=40_000,
        workers=2,
        checkpoint_every=5,
        eval_episodes=20,
    ),
}


def make_config(preset: str | None = None, **overrides: Any) -> PPOConfig:
    """``PPOConfig`` from a preset (or the defaults) with ``overrides`` applied."""
    values: dict[str, Any] = {}
    if preset is not None:
        if preset not in PRESETS:
            raise ValueError(f"preset {preset!r}: must be one of {sorted(PRESETS)}")
        values.update(PRESETS[preset])
        values["preset"] = preset
    values.update(overrides)
    return config_from_dict(values)


def config_to_dict(cfg: PPOConfig) -> dict[str, Any]:
    d = dataclasses.asdict(cfg)
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


def config_from_dict(d: dict[str, Any]) -> PPOConfig:
    names = {f.name for f in fields(PPOConfig)}
    unknown = set(d) - names
    if unknown:
        raise ValueError(f"unknown PPOConfig fields: {sorted(unknown)}")
    d = dict(d)
    for k in ("hidden", "value_hidden"):
        if d.get(k) is not None:
            d[k] = tuple(int(x) for x in d[k])
    cfg = PPOConfig(**d)
    _validate(cfg)
    return cfg


def _validate(cfg: PPOConfig) -> None:
    def check(cond: bool, name: str, allowed: str) -> None:
        if not cond:
            raise ValueError(f"PPOConfig.{name}={getattr(cfg, name)!r}: must be {allowed}")

    check(cfg.env in ("toy", "tipcue"), "env", "'toy' or 'tipcue'")
    check(cfg.backend in ("local", "ray"), "backend", "'local' or 'ray'")
    for name, limits in FIELD_LIMITS.items():
        if getattr(cfg, name) is not None:
            limits.check(getattr(cfg, name), f"PPOConfig.{name}")
    if cfg.env == "tipcue":  # (the toy's are ToyConfig's)
        from ..env.config import FIELD_LIMITS as ENV_LIMITS

        for name in ENV_FIELDS:
            if getattr(cfg, name) is not None:
                ENV_LIMITS[name].check(getattr(cfg, name), f"PPOConfig.{name}")
    check(len(cfg.hidden) >= 1 and all(h > 0 for h in cfg.hidden), "hidden", "positive sizes")
    check(cfg.policy_arch in ("mlp", "slots"), "policy_arch", "'mlp' or 'slots'")
    check(cfg.policy_arch == "mlp" or cfg.env == "tipcue", "policy_arch", "'mlp' with env='toy' (slots read the tipcue observation)")
    if cfg.env_mixture is not None:
        check(cfg.env == "tipcue", "env_mixture", "none with env='toy' (a mixture draws tipcue env configurations)")
        mixture = env_mixture(cfg)  # raises on a spec the parser or the env refuses
        check(cfg.max_agents is None or cfg.max_agents >= mixture.max_satellites, "max_agents",
              f"none or >= the mixture's largest n_satellites ({mixture.max_satellites})")
    else:
        check(cfg.max_agents is None, "max_agents", "none without --env-mixture (it pads a mixture's envs)")
    from .mixture import WEIGHTINGS

    check(cfg.mixture_weighting in WEIGHTINGS, "mixture_weighting", f"one of {WEIGHTINGS}")
    for name in cfg.loggers.split(","):
        check(name.strip() in ("", "csv", "tensorboard"), "loggers", "a comma list of csv, tensorboard")


def base_env_options(cfg: PPOConfig) -> dict[str, Any]:
    """The tipcue env's constructor arguments of ``cfg``'s flags (an env mixture overrides its keys)."""
    orbits = cfg.episode_orbits
    if isinstance(orbits, float) and orbits.is_integer():
        orbits = int(orbits)  # EnvConfig's field is an int (15) unless fractions are allowed
    return {
        "constellation": cfg.constellation,
        "n_satellites": cfg.n_satellites,
        "target_rate_per_hour": cfg.target_rate_per_hour,
        "comm": cfg.comm,
        "episode_orbits": orbits,
        "n_obs_targets": cfg.n_obs_targets,
        **cfg.env_options,
    }


def env_mixture(cfg: PPOConfig):
    """The :class:`~tipcue.rl.mixture.EnvMixture` of ``cfg.env_mixture`` (None without one), every
    configuration checked against the env's own limits."""
    if cfg.env_mixture is None:
        return None
    from .mixture import EnvMixture

    options = base_env_options(cfg)
    mixture = EnvMixture.parse(cfg.env_mixture, options, cfg.mixture_weighting)
    mixture.check(options)
    return mixture
