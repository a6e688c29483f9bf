"""The simulated tank: guppies (SPEC 11), the world behind controller.world.World, the camera renderer."""
