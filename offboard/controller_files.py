"""The controller's YAML layers: ``config/controllers/defaults.yaml``, then the variant's file.

Shared by the paper's scenarios (:mod:`offboard.scenario`) and the daemon's settings
(:mod:`offboard.daemon.config`), so the daemon loads its controller without the paper simulator.
"""

from __future__ import annotations

from offboard.conf import CONFIG_DIR, ConfigError, Layers
from offboard.control.config import AUTOPILOT_VARIANT

#: The controller variants, each a file ``config/controllers/<variant>.yaml``; ``autopilot`` is no law of this
#: project but the autopilot's own position control (offboard/daemon/output.py, ``AutopilotOutput``).
VARIANTS = ("robust", "paper", "sbc", "pid", AUTOPILOT_VARIANT)
#: The variants that are a law of this project (what a simulation without an autopilot can fly).
LAW_VARIANTS = ("robust", "paper", "sbc", "pid")


def controller_layers(layers: Layers, variant: str, prefix: tuple[str, ...] = ("controller",),
                      variants: tuple[str, ...] = VARIANTS) -> None:
    """Add ``config/controllers/defaults.yaml`` and the variant's file under *prefix*; *variants*: those allowed
    (:data:`LAW_VARIANTS` where there is no autopilot to fly ``autopilot``: the paper's plant)."""
    key = '.'.join((*prefix, 'variant'))
    if variant in VARIANTS and variant not in variants:
        raise ConfigError(f"{layers.source_of(key)}: {key}: {variant!r} is the autopilot's own position control, "
                          f"and there is no autopilot here; expected one of {list(variants)} (fly 'autopilot' with "
                          "offboard run, offboard hil run or offboard demo)")
    if variant not in variants:
        raise ConfigError(f"{layers.source_of(key)}: {key}: unknown variant {variant!r}; "
                          f"expected one of {list(variants)}")
    layers.add_file(CONFIG_DIR / "controllers" / "defaults.yaml", prefix)
    layers.add_file(CONFIG_DIR / "controllers" / f"{variant}.yaml", prefix)
