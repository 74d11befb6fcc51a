"""The `apprentice` command: one module per command group."""
