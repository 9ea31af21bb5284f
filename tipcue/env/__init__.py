"""The environment: PettingZoo ParallelEnv (+ Gymnasium single-agent view) of the async semi-MDP."""

from .config import EnvConfig
from .gym_env import TipCueGymEnv
from .metrics import EpisodeMetrics, episode_metrics
from .observation import ObsLayout
from .parallel import ArrayStep, TipCueParallelEnv, agent_name
from .views import ObservationOnlyParallelEnv

__all__ = [
    "ArrayStep", "EnvConfig", "EpisodeMetrics", "ObservationOnlyParallelEnv", "TipCueGymEnv", "TipCueParallelEnv", "ObsLayout", "agent_name",
    "episode_metrics",
]
