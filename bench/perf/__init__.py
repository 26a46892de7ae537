"""Benchmarks (bench perf): decision loop, twin world, training, protocol codec, world step."""
