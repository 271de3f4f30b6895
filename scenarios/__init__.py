"""Scenario files, the multi-rate runner, metrics, recordings and the `mjdrive` CLI."""
