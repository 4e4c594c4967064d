"""Where batches of independent work run: serially, in a process pool, or on Dask.

Knows nothing of what the work computes.
"""
