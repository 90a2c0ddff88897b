"""The project's version (one place: :data:`mc.__version__`, the manifests, the Dask version check)."""
__version__ = "0.1.0"
