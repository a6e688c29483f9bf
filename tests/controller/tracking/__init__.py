"""Tests of controller/tracking/: the camera tracker."""
