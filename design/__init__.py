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
from .lqr import (
    FEEL_Q_SCALE,
    BrysonMaxima,
    LqrBatchInfo,
    RiccatiError,
    bryson_weights,
    feel_lqr_design,
    feel_lqr_weights,
    lqr,
    lqr_batch,
    lqr_design,
)
from .regions import DEFAULT_REGION, PoleRegion, parse_region
from .robust import (
    IntervalCertificate,
    RobustCertificate,
    certify_robust,
    emulation_closed_loop_affine,
)

__all__ = [
    "DEFAULT_DAMPING_RANGE",
    "DEFAULT_REGION",
    "EXPORT_METHODS",
    "FEEL_Q_SCALE",
    "BrysonMaxima",
    "Certificate",
    "CertificateBatch",
    "CertificateMethod",
    "CertificateStatus",
    "DampingResult",
    "DampingSchedule",
    "IntervalCertificate",
    "LqrBatchInfo",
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
    "check_prefix",
    "damping_schedule",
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
    "lqr",
    "lqr_batch",
    "lqr_design",
    "optimal_damping",
    "parse_region",
]
