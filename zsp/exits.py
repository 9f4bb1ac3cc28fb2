"""The exit codes of every ``zsp`` command (re-exported by :mod:`zsp.console`; cheap to import).

0 success, 1 some drone (or vehicle) failed while the others were done, 2 bad input (one line
naming the file, field and value), 130 interrupted.
"""

__all__ = ["EXIT_OK", "EXIT_FAILED", "EXIT_BAD_INPUT", "EXIT_INTERRUPTED"]

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130
