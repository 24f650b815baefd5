"""truckdyn.rig: virtual test rigs and test-data I/O."""

from truckdyn.rig.damper import (
    DEFAULT_AMPS,
    DEFAULT_FREQS,
    at_current,
    current_matrix_test,
    qct545_test,
    random_test,
    simulate_damper,
    sine_matrix_test,
    sine_test,
)
from truckdyn.rig.damper_data import (
    DamperTest,
    DamperTestData,
    read_damper_csv,
    write_damper_csv,
)
from truckdyn.rig.leaf_spring import (
    LeafSpringTest,
    preload_cycle_test,
    sine_cycles_test,
    stepwise_test,
)

__all__ = [
    "DEFAULT_AMPS",
    "DEFAULT_FREQS",
    "DamperTest",
    "DamperTestData",
    "LeafSpringTest",
    "at_current",
    "current_matrix_test",
    "preload_cycle_test",
    "qct545_test",
    "random_test",
    "read_damper_csv",
    "simulate_damper",
    "sine_cycles_test",
    "sine_matrix_test",
    "sine_test",
    "stepwise_test",
    "write_damper_csv",
]
