"""Collision detection (broad and narrow phase, CCD) and response, called by solvers."""
