"""Learners: tabular Q-learning, Sarsa and Sarsa(lambda); REINFORCE."""
