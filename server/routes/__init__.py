"""The REST API, one module per resource (fish, experiments, trials, live, health).

Reading handlers are ``async``: SQLite reads take well under a millisecond and a hop to the thread pool
costs more. Changing handlers are plain functions (run in the thread pool): they may wait for a
database lock or, for stop and abort, for the trial to be stored.
"""
