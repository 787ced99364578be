"""``python -m aidm.cli ...``: the same as the ``aidm`` console script."""

from aidm.cli.main import main

main()
