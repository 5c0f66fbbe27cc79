"""Internal support: machine-independent arithmetic, the numba kernel cache and
pickling.  Not part of the public API."""
