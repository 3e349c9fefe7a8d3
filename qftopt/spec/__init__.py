"""The problem: the spec format and its validation (:mod:`~qftopt.spec.format`), controller
structures and spec kinds (:mod:`~qftopt.spec.format.structures`), the plant family
(:mod:`~qftopt.spec.format.members`), python-control systems given as blocks
(:mod:`~qftopt.spec.format.tf_text`).
"""
