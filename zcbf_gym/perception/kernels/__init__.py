"""Compiled (numba) kernels of the per-scan hot path, one module per stage.

Kernels take and return plain numpy arrays and scalars; the Python layer around them
(:mod:`zcbf_gym.perception`) keeps the structure, the config and the validation. Each
kernel has a numpy reference in the stage's own module, selected with
``PerceptionConfig(backend="numpy")``; the tests in ``tests/perception/kernels`` compare
the two. Kernels are compiled lazily on first call and cached on disk (``cache=True``),
so a second process loads them instead of compiling again.
"""
