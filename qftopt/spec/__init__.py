"""The problem: the spec format and its validation (:mod:`~qftopt.spec.format`), controller
structures (:mod:`~qftopt.spec.structures`), the plant family (:mod:`~qftopt.spec.members`),
measured frequency-response data (:mod:`~qftopt.spec.frd`), python-control systems given as
blocks (:mod:`~qftopt.spec.tf_text`), the ``views:`` section (:mod:`~qftopt.spec.views`), proper
controllers and loops (:mod:`~qftopt.spec.proper`), tunables at their box limits
(:mod:`~qftopt.spec.box`). The spec kinds live in :mod:`qftopt.kinds`.
"""
