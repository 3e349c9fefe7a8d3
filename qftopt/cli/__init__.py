"""The command line ``qftopt``: a thin layer over the public API.

:mod:`~qftopt.cli.commands` (the parser, ``solve`` and ``check``), :mod:`~qftopt.cli.certify`
(the certifier's flags), :mod:`~qftopt.cli.views`
(``plot``, ``report``), :mod:`~qftopt.cli.simulate` (``simulate``).
"""

from qftopt.cli.commands import main

__all__ = ["main"]
