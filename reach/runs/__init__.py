"""What a run is, beneath training and evaluation alike.

- :mod:`~reach.runs.config`: ``reach train``'s configuration (the schema of config.json),
  and what a run means for the envs and the agent;
- :mod:`~reach.runs.rundir`: the run directory's layout and lock, config.json's schema
  version and migration, metrics, checkpoint rotation;
- :mod:`~reach.runs.checkpoint`: safe loading, verification and atomic writing of
  checkpoints;
- :mod:`~reach.runs.policy`: a run's greedy policy from its checkpoint (one entry point,
  as Stable-Baselines3's ``load``), for eval, record, report, teachers and pretrained;
- :mod:`~reach.runs.teachers`: the state teachers of the sim-to-real pipeline;
- :mod:`~reach.runs.rollout`: the one episode loop.
"""
