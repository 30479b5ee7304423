"""Body meshes: loading, the parametric default avatar, landmarks."""
