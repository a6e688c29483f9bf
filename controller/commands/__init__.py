"""One module per `tankside` sub-command; each defines ``register(subparsers)``."""
