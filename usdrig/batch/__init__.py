"""Many usdrig jobs from one manifest: a local process pool, a Dask cluster or a farm (OpenJD)."""
