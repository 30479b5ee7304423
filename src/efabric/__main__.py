"""`python -m efabric`: the `efabric` command."""

from efabric.cli.main import main

main()
