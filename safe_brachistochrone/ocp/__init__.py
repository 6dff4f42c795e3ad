"""safe_brachistochrone.ocp.problem."""
