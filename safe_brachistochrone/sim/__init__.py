"""safe_brachistochrone.sim."""
