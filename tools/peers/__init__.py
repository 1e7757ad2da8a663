"""Work-precision comparison of neurospike with the tools a user would otherwise pick.

Every tool simulates the same closed loops (``problems``) over the same horizon; its spike
times are compared with the mpmath reference (``oracle``) and its wall time per spike measured
side by side in one process (``comparison``); ``report`` writes the table and the figure.
One module per peer: ``neurospike_run``, ``scipy_ivp``, ``heyoka_taylor``, ``fixed_step``.
The drivers are ``tools/bench_peers.py`` and ``tools/bench_scale.py``.
"""
