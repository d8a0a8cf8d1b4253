"""Appearance, domains and renderers between the simulator and the agent."""
