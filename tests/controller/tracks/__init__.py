"""Tests of controller/tracks/: the track files."""
