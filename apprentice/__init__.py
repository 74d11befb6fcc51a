"""The application: the `make train` pipeline, the round trips, batch evaluation, reports, the CLI."""
