"""Views of a design: QFT bounds, the prefilter, step responses, figures and text.

:mod:`~qftopt.views.settings.settings` (what the views share), :mod:`~qftopt.views.settings.bounds`,
:mod:`~qftopt.views.settings.prefilter`, :mod:`~qftopt.views.settings.timedomain`, :mod:`~qftopt.views.settings.plot`,
:mod:`~qftopt.views.settings.text`.
"""
