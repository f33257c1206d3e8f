"""One module per ``shakenv`` sub-command, each with ``register(subparsers)``."""
