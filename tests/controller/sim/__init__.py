"""Tests of controller/sim/: the simulated tank and guppy."""
