"""One tank as the service drives it: its record and set-up, the trial's start, live state and end, the worker
process that runs the control loop, and the registry of several tanks (docs/architecture.md)."""
