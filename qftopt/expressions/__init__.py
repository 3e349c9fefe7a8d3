"""The expression language (:mod:`~qftopt.expressions.expr`) and its exact zero/pole/gain
arithmetic (:mod:`~qftopt.expressions.zpk`).

The bottom stage: the spec loader needs it to check that a bound is proper, and every later
stage evaluates expressions with it.
"""
