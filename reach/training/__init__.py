"""Training: the run directory, the loops of every policy kind, resume, supervised data.

- :mod:`~reach.training.config`: ``reach train``'s configuration and what it means for the
  envs and the agent;
- :mod:`~reach.training.rundir`: the run directory's layout, config.json's schema
  version, metrics, checkpoint rotation;
- :mod:`~reach.training.loop`: the RL loop (DQN, DDPG);
- :mod:`~reach.training.resume`: resume checks and the exact state;
- :mod:`~reach.training.pretrain`: DQN's supervised start;
- :mod:`~reach.training.checkpoint`: safe loading and atomic writing of checkpoints.
"""

from reach.agents.ddpg import DDPGConfig
from reach.agents.dqn import DQNConfig
from reach.training.config import TrainConfig
from reach.training.loop import train
from reach.training.rundir import RunDir

__all__ = ["DDPGConfig", "DQNConfig", "RunDir", "TrainConfig", "train"]
