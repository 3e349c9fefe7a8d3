"""The independent checker (numpy and python-control, no CasADi): the verdict
(:mod:`~qftopt.verify.check`), closed-loop stability (:mod:`~qftopt.verify.stability`) and loop
margins (:mod:`~qftopt.verify.margins`).

It imports nothing from :mod:`qftopt.synthesis.rounds` or :mod:`qftopt.views.settings`: the judge does not
share code with what it judges.
"""
