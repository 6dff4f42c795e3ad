"""cforce.cobstacle.depth_map."""
