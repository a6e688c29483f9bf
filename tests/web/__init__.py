"""Tests of the panel (web/) in headless Chromium against a real service (all integration)."""
