"""Benchmarks behind `pallet bench`; each module exposes run(repeats, seed) -> (metrics, config)."""
