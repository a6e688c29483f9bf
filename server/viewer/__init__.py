"""The 3-D view of the tank (viser): the scene and its relay through the service (docs/web.md)."""
