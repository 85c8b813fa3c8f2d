"""Pure sliding-mode kernels and tables: plain functions of floats and arrays (NumPy and Numba).

Nothing here knows about blocks, diagrams or grids. Engine kernels follow the
contract of :mod:`slidingmode.blocks._base` (``update(x, u, p, tau, y)``); to call one directly,
build ``p`` with :func:`kernel_params`.
"""

from slidingmode.algorithms._first_order import (
    smc_boundary_layer_update,
    smc_implicit_update,
    smc_sign_update,
)
from slidingmode.algorithms._gains import (
    QC_ALPHA_FACTOR,
    GainSuggestion,
    SuperTwistingGains,
    TwistingCheck,
    check_twisting_gains,
    suggest_gains,
    super_twisting_gains,
)
from slidingmode.algorithms._impedance import (
    master_impedance_update,
    slave_impedance_acc_update,
    slave_impedance_update,
    slave_pd_update,
)
from slidingmode.algorithms._levant import (
    LEVANT_2003_SEQUENCE,
    MAX_TABULATED_ORDER,
    NONRECURSIVE_GAINS,
    RECURSIVE_SEQUENCE,
    default_lam,
    explicit_kernel,
    k_to_lam,
    lam_to_k,
    nonrecursive_coefficients,
    recursive_coefficients,
    red_implicit,
    red_nonrecursive_euler,
    red_nonrecursive_taylor,
    red_recursive_euler,
    red_recursive_taylor,
    std_implicit_solve,
)
from slidingmode.algorithms._observers import (
    sbs_observe,
    sbs_update_euler,
    sto_observe,
    sto_update_euler,
    sto_update_implicit,
)
from slidingmode.algorithms._quasi_continuous import (
    LEVANT_QC_BETA,
    qc_closed_form_r2,
    qc_closed_form_r3,
    qc_kernel,
    qc_psi,
    qc_update,
    quasi_continuous_control,
)
from slidingmode.algorithms._super_twisting import (
    sta_implicit_step,
    sta_update_euler,
    sta_update_implicit,
)
from slidingmode.algorithms._twisting import (
    nested_update,
    twisting_implicit_solve,
    twisting_implicit_update,
    twisting_update,
)
from slidingmode.algorithms._util import kernel_params, sat, sgn, spow, upow

__all__ = [
    # helpers, and the parameter tuple to call a kernel directly
    "sat", "sgn", "spow", "upow", "kernel_params",
    # Levant's robust exact differentiator and the super-twisting differentiator
    "RECURSIVE_SEQUENCE", "LEVANT_2003_SEQUENCE", "NONRECURSIVE_GAINS", "MAX_TABULATED_ORDER",
    "default_lam", "lam_to_k", "k_to_lam", "recursive_coefficients", "nonrecursive_coefficients",
    "red_recursive_euler", "red_recursive_taylor", "red_nonrecursive_euler", "red_nonrecursive_taylor",
    "explicit_kernel", "red_implicit", "std_implicit_solve",
    # controllers
    "LEVANT_QC_BETA", "qc_psi", "qc_update", "qc_kernel", "qc_closed_form_r2", "qc_closed_form_r3",
    "quasi_continuous_control",
    "sta_update_euler", "sta_update_implicit", "sta_implicit_step",
    "twisting_update", "twisting_implicit_update", "twisting_implicit_solve", "nested_update",
    "smc_sign_update", "smc_boundary_layer_update", "smc_implicit_update",
    # observers
    "sto_update_euler", "sto_update_implicit", "sbs_update_euler", "sto_observe", "sbs_observe",
    # gain selection
    "QC_ALPHA_FACTOR", "GainSuggestion", "suggest_gains", "SuperTwistingGains", "super_twisting_gains",
    "TwistingCheck", "check_twisting_gains",
]
# teleoperation (18.30-18.36)
__all__ += ["master_impedance_update", "slave_impedance_update", "slave_impedance_acc_update", "slave_pd_update"]
