"""cforce.testing."""
