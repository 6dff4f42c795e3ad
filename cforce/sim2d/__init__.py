"""cforce.sim2d.simulate."""
