"""Views of a design: QFT bounds, the prefilter, step responses, figures and text.

:mod:`~qftopt.views.settings` (what the views share), :mod:`~qftopt.views.bounds`,
:mod:`~qftopt.views.prefilter`, :mod:`~qftopt.views.timedomain`, :mod:`~qftopt.views.plot`,
:mod:`~qftopt.views.text`.
"""
