"""Utilities below every package: atomic files, provenance, executors, processes' lifetime.

``hfv_gym.util`` sits under ``agents`` and ``benchmarks`` (both use it) and imports nothing from
them. Its modules import only the standard library at load time; ``filelock`` and ``ray`` are
imported by the functions that need them.
"""
