"""Tankside's controller: everything that runs the tank. It knows nothing of HTTP or databases."""

__version__ = "0.1.0"
