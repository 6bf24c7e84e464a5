"""The command-line commands, one module per stage; ``iterplan.cli`` loads them lazily."""
