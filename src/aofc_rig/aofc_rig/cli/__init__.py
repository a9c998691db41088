"""The `rig` command: its parser (arguments) and what each subcommand does (main, operate)."""
