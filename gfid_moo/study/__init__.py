"""Comparison studies: study files, the runner (serial or Dask), analysis and figures."""
