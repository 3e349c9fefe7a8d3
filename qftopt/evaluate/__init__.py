"""Numeric evaluation of a spec (numpy, no CasADi): frequency responses and exact transfer
functions per member (:mod:`~qftopt.evaluate.response`), and their export as python-control
systems (:mod:`~qftopt.evaluate.interop`).
"""
