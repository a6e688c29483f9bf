"""The Tankside service: trial queue, fish, experiments, the tank controller and the live stream."""
