"""The simulated tank: guppies (docs/method.md §11), the world behind controller.world.World, the camera renderer."""
