"""The commit of the code, read here by modules of ``benchmarks`` that name it through ``agents``;
defined once in :mod:`hfv_gym.util.provenance`."""

from hfv_gym.util.provenance import commit

__all__ = ["commit"]
