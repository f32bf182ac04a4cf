"""The base of every error a user can fix: its message names the problem and the remedy.

The command line prints such errors without a traceback and exits with status 1.
"""


class AiaError(Exception):
    pass
