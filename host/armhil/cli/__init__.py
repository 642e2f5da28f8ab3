"""armctl subcommands."""
