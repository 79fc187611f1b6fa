"""The controller's YAML layers: ``config/controllers/defaults.yaml``, then the variant's file.

Shared by the paper's scenarios (:mod:`offboard.scenario`) and the daemon's settings
(:mod:`offboard.daemon.config`), so the daemon loads its controller without the paper simulator.
"""

from __future__ import annotations

from offboard.conf import CONFIG_DIR, ConfigError, Layers

#: The controller variants, each a file ``config/controllers/<variant>.yaml``.
VARIANTS = ("robust", "paper", "sbc", "pid")


def controller_layers(layers: Layers, variant: str, prefix: tuple[str, ...] = ("controller",)) -> None:
    """Add ``config/controllers/defaults.yaml`` and the variant's file under *prefix*."""
    if variant not in VARIANTS:
        raise ConfigError(f"{layers.source_of('.'.join((*prefix, 'variant')))}: "
                          f"{'.'.join((*prefix, 'variant'))}: unknown variant {variant!r}; "
                          f"expected one of {list(VARIANTS)}")
    layers.add_file(CONFIG_DIR / "controllers" / "defaults.yaml", prefix)
    layers.add_file(CONFIG_DIR / "controllers" / f"{variant}.yaml", prefix)
