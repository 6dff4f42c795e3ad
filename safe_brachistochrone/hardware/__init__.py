"""safe_brachistochrone.hardware."""
