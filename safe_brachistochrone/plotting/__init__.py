"""safe_brachistochrone.plotting."""
