"""2D cutting patterns: DXF and GarmentCode import, contours, pieces, seams, Triangle meshing."""
