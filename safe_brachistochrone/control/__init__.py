"""safe_brachistochrone.control."""
