"""The REST API, one module per resource (fish, experiments, trials, live, health)."""
