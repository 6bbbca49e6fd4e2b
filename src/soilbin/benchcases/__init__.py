"""Benchmark cases shared with LIGGGHTS and Yade.

:mod:`soilbin.benchcases.settling` rebuilds the project's LIGGGHTS/Yade settling benchmark
exactly (``soilbin bench settle``); the measured figures are in ``benchmarks/RESULTS.md``.
"""
