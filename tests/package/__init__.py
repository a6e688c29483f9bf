"""Tests of the repository as a whole: the import layering, the method's document, the built wheel."""
