"""The subcommands of the `handmap` command line, one module each."""
