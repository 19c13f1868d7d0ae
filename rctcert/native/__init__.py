"""C sources of the compiled kernels, shipped as package data (compiled by rctcert.compiled)."""
