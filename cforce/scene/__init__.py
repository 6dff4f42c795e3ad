"""cforce.scene.scene_file."""
