"""The robot: the link protocol of the real robot and the simulated differential drive (docs/method.md §7)."""
