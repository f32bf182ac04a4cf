"""`aia bench sweep`: the paper's tables and ablations as resumable sweeps of teaching sessions.

config (what a sweep is) -> plan (what is still to do) -> executors (local processes or Ray)
running jobs (a shared round-0 base, or a cell) -> store (results on disk) -> report (tables
and figures beside the paper's).
"""
