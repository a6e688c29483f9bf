"""Tests of controller/analysis/."""
