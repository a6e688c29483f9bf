"""Tests of controller/hardware/: the real tank's cameras, pose sources and robot link (emulated)."""
