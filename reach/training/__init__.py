"""Training: the loops of every policy kind, resume, supervised data (what a run is, its
directory, configuration and checkpoints, lives beneath in :mod:`reach.runs`).

- :mod:`~reach.training.loop`: the RL loop (DQN, DDPG);
- :mod:`~reach.training.resume`: resume checks and the exact state;
- :mod:`~reach.training.pretrain`: DQN's supervised start;
- :mod:`~reach.training.recipes`: named configurations;
- :mod:`~reach.training.supervised`, ``fit``, ``distill``: the sim-to-real pipeline.
"""

from reach.agents.ddpg import DDPGConfig
from reach.agents.dqn import DQNConfig
from reach.runs.config import TrainConfig
from reach.runs.rundir import RunDir
from reach.training.loop import train

__all__ = ["DDPGConfig", "DQNConfig", "RunDir", "TrainConfig", "train"]
