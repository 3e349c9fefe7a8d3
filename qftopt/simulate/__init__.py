"""Validation on the nonlinear servo: the ``simulation:`` section of a spec
(:mod:`~qftopt.simulate.run.section`) and the closed-loop runs (:mod:`~qftopt.simulate.run.run`) on
:mod:`qftopt.models.pneumatic`.
"""
