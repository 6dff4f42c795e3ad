"""safe_brachistochrone.injury.models."""
