"""Results: .trj trajectories, .wvt wavelet compression, exports (glTF, VRML, Inventor, OBJ, 3DS)."""
