"""Experiments and their reports: evaluation tables, cross-density transfer, the distributed check, DRL comparison, formation cases, the fault campaign."""
