"""Benchmarks other than ``perf world``."""

from __future__ import annotations


def main(args) -> int:
    raise SystemExit(f"bench perf {args.what}: not available yet")
