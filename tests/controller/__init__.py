"""Tests of controller/ (one file per module or package it tests; sub-folders mirror controller's)."""
