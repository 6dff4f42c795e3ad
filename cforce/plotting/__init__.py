"""cforce.plotting."""
