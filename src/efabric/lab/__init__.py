"""Virtual fabric laboratory: KES-F, FAST, ASTM D1388, Cusick and buckling rigs; fabric library."""
