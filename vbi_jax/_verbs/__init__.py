"""One module per command-line verb (see `vbi_jax.cli`)."""
