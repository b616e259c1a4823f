"""Geometry helpers: convex polytopes with facet adjacency (for the facet-switch step) and shape builders."""
