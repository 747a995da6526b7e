"""The example campaign configuration (`vbi-jax campaign --example`): the package data file
`vbi_jax/data/campaign_example.toml`, a small Monte Carlo timing campaign that runs as it is."""

from __future__ import annotations

from importlib import resources


def example_config() -> str:
    """The text of the example campaign configuration.

    Returns:
        The TOML text of `vbi_jax/data/campaign_example.toml`, every section commented (the optional
        `[safety]` and `[sensitivity]` sections commented out, with their defaults).
    """
    return resources.files("vbi_jax").joinpath("data/campaign_example.toml").read_text(encoding="utf-8")


#: the example campaign configuration's text (`example_config`)
EXAMPLE_CONFIG = example_config()
