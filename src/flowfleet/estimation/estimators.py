"""Estimators the simulator runs: per-vehicle flow observers of chapter 4.

Each vehicle k measures its position (exactly, or with noise g_k, (4.25)) and knows its
flow-relative heading; it integrates the observer (4.2) (uniform flow) or (4.16)
(uniformly rotating flow with known rate Omega) and steers with the estimated centers
(4.6) and kinematics (4.1), i.e. the control laws (4.9), (4.14) and (4.23).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from .base import Estimator, FlowEstimate
from .lemma8 import lemma8_constants
from .noise import BoundedNoise, GaussianNoise
from .observers import rotating_observer_rates, uniform_observer_rates

__all__ = ["ObserverEstimator"]


class ObserverEstimator(Estimator):
    """Per-vehicle observer of a uniform flow (4.2), or of a rotating one (4.16) if Omega != 0.

    Parameters
    ----------
    K1, K2 : float
        Observer gains (Lemma 4: K1 = 2 sqrt(K2); Lemma 6: K2 = (K1^2 - Omega^2)/4).
    Omega : float
        Known rotation rate of the flow; 0 selects the uniform-flow observer (4.2).
    initial_flow : complex
        Initial flow estimate f_hat(0) of every vehicle.
    noise : GaussianNoise or BoundedNoise, optional
        Position-measurement noise g of (4.25), drawn once per step.
    """

    state_names: ClassVar[tuple[str, ...]] = ("r_hat", "f_hat")

    def __init__(self, K1: float, K2: float, Omega: float = 0.0, initial_flow: complex = 0j,
                 noise: GaussianNoise | BoundedNoise | None = None) -> None:
        self.K1, self.K2, self.Omega = float(K1), float(K2), float(Omega)
        self.initial_flow = complex(initial_flow)
        self.noise = noise
        self.kind = "rotating_observer" if self.Omega else "uniform_observer"
        self._g: NDArray | float = 0.0

    def _measured(self, r: NDArray) -> NDArray:
        """Measured position r_tilde = r + g, eq. (4.25)."""
        return r + self._g

    def initial_state(self, r0: NDArray, z0: NDArray, rng: np.random.Generator
                      ) -> dict[str, NDArray]:
        self.begin_step(0.0, r0, rng)
        return {"r_hat": np.array(self._measured(r0), dtype=complex),
                "f_hat": np.full(r0.shape, self.initial_flow, dtype=complex)}

    def begin_step(self, t: float, r: NDArray, rng: np.random.Generator) -> None:
        self._g = 0.0 if self.noise is None else self.noise.sample(r.shape, rng)

    def rates(self, t: float, r: NDArray, z: NDArray, state: dict[str, NDArray],
              v0: float) -> dict[str, NDArray]:
        if self.Omega:
            r_dot, f_dot = rotating_observer_rates(z, state["r_hat"], state["f_hat"],
                                                   self._measured(r), self.K1, self.K2,
                                                   self.Omega, v0)
        else:
            r_dot, f_dot = uniform_observer_rates(z, state["r_hat"], state["f_hat"],
                                                  self._measured(r), self.K1, self.K2, v0)
        return {"r_hat": r_dot, "f_hat": f_dot}

    def estimate(self, t: float, r: NDArray, z: NDArray, state: dict[str, NDArray],
                 v0: float) -> FlowEstimate:
        f_dot = self.rates(t, r, z, state, v0)["f_hat"]
        return FlowEstimate(state["r_hat"], state["f_hat"], f_dot)

    def diagnostics(self, t: float, r: NDArray, z: NDArray, state: dict[str, NDArray],
                    f_true: NDArray, v0: float) -> dict[str, NDArray]:
        """Estimates, measured positions and the errors z1 = r_hat - r, z2 = f_hat - f."""
        return {
            "r_hat": state["r_hat"],
            "f_hat": state["f_hat"],
            "r_measured": np.broadcast_to(self._measured(r), r.shape),
            "z1": state["r_hat"] - r,
            "z2": state["f_hat"] - f_true,
        }

    def lyapunov_terms(self, t: float, r: NDArray, state: dict[str, NDArray],
                       f_true: NDArray) -> dict[str, NDArray]:
        """Observer part (||z1||^2 + ||z2||^2)/2 of (4.7)/(4.21), per run."""
        z1 = state["r_hat"] - r
        z2 = state["f_hat"] - f_true
        return {"observer": 0.5 * np.sum(np.abs(z1) ** 2 + np.abs(z2) ** 2, axis=-1)}

    def lemma8(self, epsilon: float, probability: float = 0.999) -> dict[str, float] | None:
        """Lemma 8 constants (4.27)-(4.31) for this uniform observer with noisy positions.

        A Gaussian noise has no hard bound: its ``probability`` quantile stands in for it
        (as the dissertation does, whose Fig. 4.3 noise is not truncated either).
        """
        if self.noise is None or self.Omega:
            return None
        if isinstance(self.noise, GaussianNoise):
            bound = self.noise.bound_for(probability)
        else:
            bound = self.noise.bound_for()
        return lemma8_constants(self.K1, self.K2, bound, epsilon)

    def to_config(self) -> dict[str, Any]:
        return {"kind": self.kind, "K1": self.K1, "K2": self.K2, "Omega": self.Omega}
