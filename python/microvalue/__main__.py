"""``python -m microvalue``: the command line, as the ``microvalue`` command runs it."""
from ._cli import main

main()
