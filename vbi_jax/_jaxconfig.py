"""float64 everywhere: set before any array is created."""

import jax

jax.config.update("jax_enable_x64", True)
