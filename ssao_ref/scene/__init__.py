"""The scene: the camera, mesh primitives, and scene files (TOML) with the built-in scenes."""
