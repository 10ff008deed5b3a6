"""Studies: --set overrides, parameter sweeps, continuation and multi-start, locally or on Dask."""
