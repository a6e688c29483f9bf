"""Tests of controller/commands/: the `tankside` sub-commands as a user runs them."""
