"""Helpers the tests share (service processes, the panel's browser, PostgreSQL, scripted worlds and scenes, the reference data, fault injection); no tests here."""
