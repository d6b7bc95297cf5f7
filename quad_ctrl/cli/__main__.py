"""``python -m quad_ctrl.cli``: the ``quad-ctrl`` console script."""

from quad_ctrl.cli import entry

entry()
