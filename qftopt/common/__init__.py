"""What every stage shares: BLAS threads, progress on stderr, safe file output, notebook views.

Nothing here imports another part of qftopt.
"""
