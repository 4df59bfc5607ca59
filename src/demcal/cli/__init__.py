"""Command-line interface. Subcommands are imported lazily (see ``main.SUBCOMMANDS``)."""
