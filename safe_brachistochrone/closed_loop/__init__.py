"""safe_brachistochrone.closed_loop.run."""
