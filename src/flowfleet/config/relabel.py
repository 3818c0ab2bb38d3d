"""Domain errors reported under the scenario's TOML keys.

Domain code names its own parameter and condition (``ConfigError("path", ...)`` from
:class:`~flowfleet.engines.model.SimulationSettings`, ``"fix_rate"`` from a track reader);
the code that built the domain object from a scenario knows which key of which table that
parameter came from, and relabels the error with :func:`relabelled`. The message stays as
the domain wrote it.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from contextlib import contextmanager

from flowfleet.core.errors import ConfigError

__all__ = ["relabelled", "SIMULATION_KEYS", "ESTIMATION_KEYS", "BASIS_ESTIMATOR_KEYS",
           "LEMMA8_KEYS"]

#: The simulator's parameters (:func:`flowfleet.engines.simulation.simulate`, its settings
#: and the compiled drivers) -> the scenario keys they are read from.
SIMULATION_KEYS: Mapping[str, str] = {
    "path": "simulation.path",
    "method": "simulation.method",
    "control_dt": "simulation.control_dt",
    "sample_dt": "simulation.sample_dt",
    "t_final": "simulation.t_final",
    "replicates": "fleet.runs",
    "r0": "fleet.initial",
    "estimator": "estimation",
    "harmonics": "control.harmonics",
    "models": "batch",
}

#: The parameters of the position-noise models and of the information and consensus
#: filters (:mod:`flowfleet.estimation`: ``noise``, ``checks``, ``information``,
#: ``measurement``, ``packed``, ``consensus``, ``consensus_graph``, ``pi_consensus``) ->
#: the keys of ``[estimation]`` their errors are reported under where
#: :mod:`flowfleet.config.builders` builds them.
ESTIMATION_KEYS: Mapping[str, str] = {
    "sigma": "estimation.noise.sigma",
    "bound": "estimation.noise.bound",
    "probability": "estimation.noise.probability",
    "n_coefficients": "estimation.n_coefficients",
    "forgetting": "estimation.forgetting",
    "prior": "estimation.prior",
    "ridge": "estimation.prior",
    "prior_mean": "estimation.prior_mean",
    "rtol": "estimation.rtol",
    "R": "estimation.R",
    "H": "estimation.H",
    "z": "estimation.z",
    "psi": "estimation.psi",
    "f": "estimation.f",
    "state": "estimation.state",
    "C": "estimation.C",
    "y": "estimation.y",
    "Y": "estimation.Y",
    "i": "estimation.i",
    "xi": "estimation.consensus.xi",
    "k_p": "estimation.consensus.k_p",
    "k_i": "estimation.consensus.k_i",
    "dt": "estimation.consensus.dt",
    "p": "estimation.consensus.p",
    "graph": "estimation.consensus.graph",
    "method": "estimation.consensus.method",
    "packed": "estimation.consensus.packed",
    "u": "estimation.consensus.u",
    "tau": "estimation.consensus.tau",
    "eta": "estimation.consensus.eta",
}

#: What a basis estimator (:class:`flowfleet.estimation.estimators.BasisFlowEstimator`)
#: does during the run: the filter updates, and the sparse selection at the end of the
#: warm-up (:func:`flowfleet.estimation.sparse.select_cosine_terms` and the basis of the
#: chosen terms) -> the keys of ``[estimation]``.
BASIS_ESTIMATOR_KEYS: Mapping[str, str] = {
    **ESTIMATION_KEYS,
    "positions": "estimation.sparse.positions",
    "flows": "estimation.sparse.flows",
    "n_terms": "estimation.sparse.n_terms",
    "method": "estimation.sparse.method",
    "X": "estimation.sparse.X",
    "Y": "estimation.sparse.Y",
    "n_x": "estimation.sparse.n_x",
    "n_y": "estimation.sparse.n_y",
    "basis.X": "estimation.basis.X",
    "basis.Y": "estimation.basis.Y",
    "basis.indices": "estimation.basis.indices",
}

#: The constants of Lemma 8 (:func:`flowfleet.estimation.lemma8.lemma8_constants`, from
#: a uniform observer's gains and its noise model) -> the keys of ``[estimation]``.
LEMMA8_KEYS: Mapping[str, str] = {
    "K1": "estimation.K1",
    "K2": "estimation.K2",
    "epsilon": "estimation.epsilon",
    "noise_bound": "estimation.noise.bound",
    "probability": "estimation.noise.probability",
}


@contextmanager
def relabelled(keys: Mapping[str, str]) -> Iterator[None]:
    """Report a domain object's :class:`ConfigError` under the scenario's TOML key.

    Inside this block an error whose field is a key of ``keys`` is raised again, of the
    same class and with the same message, under ``keys[field]`` (``"fix_rate"`` ->
    ``"target.fix_rate"``). Other errors pass unchanged.
    """
    try:
        yield
    except ConfigError as err:
        if err.field not in keys:
            raise
        raise type(err)(keys[err.field], err.message) from None
