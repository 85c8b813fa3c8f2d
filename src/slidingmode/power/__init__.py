"""Power networks beneath the machine models: data, power flow, faults and Kron reduction (docs: models/smib#fault,
docs: models/multimachine#reduction).

Plain NumPy/SciPy (and PYPOWER for the admittance matrix and the Newton power
flow), below the plants (layers import only downward): a MATPOWER-format
:class:`PowerCase` with its :class:`MachineTable` (one machine schema,
:data:`MACHINE_FIELDS`; shipped cases ``"wscc9"`` and ``"ieee39"``), :func:`power_flow`, and the
reduced networks the multi-machine models read as matrix parameters
(:func:`reduced_admittance`, :func:`fault_sequence`), plus the SMIB stages'
Thevenin equivalents (:func:`smib_thevenin`).

The critical-clearing-time search runs scenarios, so it lives upstairs:
:func:`slidingmode.analysis.critical_clearing_time`.

Examples
--------
>>> from slidingmode.power import load_case, fault_sequence
>>> seq = fault_sequence(load_case("wscc9"), fault_bus=7, trip_line="5-7")
>>> seq.prefault.shape
(3, 3)
"""

from slidingmode.power._case import (
    MACHINE_FIELDS,
    SHIPPED_CASES,
    TYPICAL_MACHINE,
    MachineField,
    MachineTable,
    PowerCase,
    case_from_json,
    case_from_ppc,
    load_case,
)
from slidingmode.power._flow import PowerFlow, bus_admittance, power_flow
from slidingmode.power._reduce import (
    TRIP_MODES,
    FaultSequence,
    Thevenin,
    angle_references,
    classical_equilibrium,
    electrical_power,
    fault_sequence,
    internal_emfs,
    kron_reduce,
    load_admittances,
    machine_currents,
    one_axis_equilibrium,
    reduced_admittance,
    relative_angles,
    rotor_angle_separation,
    smib_thevenin,
)

__all__ = ["PowerCase", "MachineTable", "MachineField", "MACHINE_FIELDS", "TYPICAL_MACHINE", "SHIPPED_CASES",
           "load_case", "case_from_ppc", "case_from_json", "PowerFlow", "power_flow",
           "bus_admittance", "internal_emfs", "load_admittances", "kron_reduce", "reduced_admittance",
           "FaultSequence", "fault_sequence", "machine_currents", "electrical_power", "classical_equilibrium",
           "one_axis_equilibrium", "Thevenin", "smib_thevenin", "TRIP_MODES", "rotor_angle_separation",
           "relative_angles", "angle_references"]
