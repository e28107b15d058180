"""Control: floating-base inverse dynamics (eq. 3-7) and the twelve controllers of the paper.

Pure numpy modules: no I/O, no clocks, no transport. Config dataclasses are
declared here and loaded by :mod:`lddaemon.core.config`.
"""
