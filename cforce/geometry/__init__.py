"""cforce.geometry."""
