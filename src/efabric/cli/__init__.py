"""The `efabric` command line: `main` (app, entry point, error boundary), `output` (what every
command prints) and one module per command group (`pattern`, `lab`, `results`, `simulate`)."""
