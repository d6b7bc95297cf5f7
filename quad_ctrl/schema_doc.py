"""Moved to :mod:`quad_ctrl.scenario.keyref`; this old path is the very same module object.

``python -m quad_ctrl.schema_doc`` still prints the key reference (``--write README.md``).
"""

import sys

from quad_ctrl._compat import alias

if __name__ == "__main__":
    from quad_ctrl.scenario.keyref import main

    sys.exit(main())
alias(__name__, "quad_ctrl.scenario.keyref")
