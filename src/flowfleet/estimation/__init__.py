"""Flow estimation from position measurements (dissertation ch. 4): observers, noise, Lemma 8."""

from flowfleet.estimation.lemma8 import envelope_rate as lemma8_envelope_rate
from flowfleet.estimation.lemma8 import (
    error_bound,
    error_envelope,
    lemma8_constants,
    lyapunov_matrix,
    lyapunov_matrix_printed,
    perturbation_bound,
    theorem10_b,
    ultimate_bound,
)
from flowfleet.estimation.noise import BoundedNoise, GaussianNoise, NoiseModel
from flowfleet.estimation.observer_errors import (
    error_decay_rate,
    error_dynamics_exponentially_stable,
    error_eigenvalues,
    error_matrix_rotating,
    error_matrix_symmetric_part,
    error_matrix_uniform,
    error_quadratic_form,
    observer_error_closed_form,
)
from flowfleet.estimation.observer_gains import (
    check_lemma4,
    check_lemma6,
    lemma4_error_closed_form,
    lemma4_gains,
    lemma4_holds,
    lemma6_eigenvalue_real_parts,
    lemma6_gains,
    lemma6_holds,
)
from flowfleet.estimation.observers import (
    estimated_centers,
    estimated_kinematics,
    rotating_observer_rates,
    uniform_observer_rates,
)

__all__ = [
    "uniform_observer_rates",
    "rotating_observer_rates",
    "error_matrix_uniform",
    "error_matrix_rotating",
    "error_eigenvalues",
    "error_decay_rate",
    "error_dynamics_exponentially_stable",
    "error_matrix_symmetric_part",
    "error_quadratic_form",
    "lemma4_gains",
    "lemma4_holds",
    "check_lemma4",
    "lemma6_gains",
    "lemma6_holds",
    "check_lemma6",
    "lemma6_eigenvalue_real_parts",
    "estimated_kinematics",
    "estimated_centers",
    "observer_error_closed_form",
    "lemma4_error_closed_form",
    "GaussianNoise",
    "BoundedNoise",
    "NoiseModel",
    "lyapunov_matrix",
    "lyapunov_matrix_printed",
    "perturbation_bound",
    "lemma8_constants",
    "lemma8_envelope_rate",
    "error_envelope",
    "ultimate_bound",
    "error_bound",
    "theorem10_b",
]
