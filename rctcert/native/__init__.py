"""Compiled code: the C sources (package data), their build-and-cache step, the ctypes kernels.

* :mod:`~rctcert.native.build`: compile C once per machine, cached by the source's hash.
* :mod:`~rctcert.native.kernels`: small symmetric eigenproblems in bulk, and vector norms
  at every vertex of a parameter box (``kernels.c``).
* ``batch_loop.c.in``: the loop :mod:`rctcert.dynamics.batch` appends to CasADi's C.
"""
