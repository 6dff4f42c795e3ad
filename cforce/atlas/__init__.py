"""cforce.atlas.atlas."""
