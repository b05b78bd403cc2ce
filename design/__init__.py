"""Designs: state-feedback gains ``u = −K x`` for the steer-by-wire plant.

The public API is flat: ``from rwsteer.design import emulation_gain, PoleRegion``.

The certificate modules import cvxpy only inside the common-``P`` SDP
(``certify_common``, ``certify_robust``), so importing the package does not pay for it.
"""

from .certificates import (
    Certificate,
    CertificateBatch,
    CertificateMethod,
    CertificateStatus,
    certify,
    certify_batch,
    certify_common,
)
from .damping import (
    DEFAULT_DAMPING_RANGE,
    DampingResult,
    DampingSchedule,
    damping_schedule,
    emulation_closed_loop_family,
    feasible_damping_intervals,
    optimal_damping,
)
from .emulation import (
    EMULATION_LAWS,
    EmulationLaw,
    back_emf_damping,
    emulation_gain,
    emulation_gain_function,
    emulation_gains,
    emulation_voltage_expression,
)
from .export_c import (
    EXPORT_METHODS,
    UnstableExportWarning,
    check_prefix,
    export_c,
)
from .feel_optimal import (
    DEFAULT_BOX_SAMPLES,
    DEFAULT_FREQUENCIES,
    FeelOptimalOptions,
    FeelOptimalResult,
    FeelOptimalStats,
    FeelOptimalWeights,
    feel_optimal_design,
)
from .lqr import (
    FEEL_Q_SCALE,
    BrysonMaxima,
    bryson_weights,
    feel_lqr_design,
    feel_lqr_weights,
    lqr_design,
)
from .methods import (
    METHODS,
    REGISTRY,
    DesignOptions,
    DesignResult,
    Method,
    MethodSpec,
    check_method,
    clean_gains,
    design,
)
from .regions import DEFAULT_REGION, PoleRegion, parse_region

# After .lqr: the function lqr (not the submodule of the same name) is rwsteer.design.lqr.
from .riccati import LqrBatchInfo, RiccatiError, lqr, lqr_batch, lyapunov_batch
from .robust import (
    IntervalCertificate,
    RobustCertificate,
    certify_robust,
    emulation_closed_loop_affine,
)

__all__ = [
    "DEFAULT_BOX_SAMPLES",
    "DEFAULT_DAMPING_RANGE",
    "DEFAULT_FREQUENCIES",
    "DEFAULT_REGION",
    "EMULATION_LAWS",
    "EXPORT_METHODS",
    "FEEL_Q_SCALE",
    "METHODS",
    "REGISTRY",
    "BrysonMaxima",
    "Certificate",
    "CertificateBatch",
    "CertificateMethod",
    "CertificateStatus",
    "DampingResult",
    "DampingSchedule",
    "DesignOptions",
    "DesignResult",
    "EmulationLaw",
    "FeelOptimalOptions",
    "FeelOptimalResult",
    "FeelOptimalStats",
    "FeelOptimalWeights",
    "IntervalCertificate",
    "LqrBatchInfo",
    "Method",
    "MethodSpec",
    "PoleRegion",
    "RiccatiError",
    "RobustCertificate",
    "UnstableExportWarning",
    "back_emf_damping",
    "bryson_weights",
    "certify",
    "certify_batch",
    "certify_common",
    "certify_robust",
    "check_method",
    "check_prefix",
    "clean_gains",
    "damping_schedule",
    "design",
    "emulation_closed_loop_affine",
    "emulation_closed_loop_family",
    "emulation_gain",
    "emulation_gain_function",
    "emulation_gains",
    "emulation_voltage_expression",
    "export_c",
    "feasible_damping_intervals",
    "feel_lqr_design",
    "feel_lqr_weights",
    "feel_optimal_design",
    "lqr",
    "lqr_batch",
    "lqr_design",
    "lyapunov_batch",
    "optimal_damping",
    "parse_region",
]
