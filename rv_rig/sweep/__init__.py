"""Tolerance studies: grids and Monte Carlo draws of reducer parameters, run on a process pool or a Dask cluster."""
