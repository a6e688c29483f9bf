"""Tests of server/: most start a real `tankside serve` process (marked integration)."""
