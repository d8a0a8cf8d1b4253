"""Evaluation harness, statistics, reports and recordings."""
