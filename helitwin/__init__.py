"""The ``helitwin`` command line: ``cli`` builds the parser, ``cmd_*`` hold the subcommands."""
