"""Output: atomic files and the manifest, plots, animation."""
