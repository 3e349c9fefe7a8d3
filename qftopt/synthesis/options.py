"""Options of a synthesis run (:func:`qftopt.synthesis.rounds.solve`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

from qftopt.synthesis import global_search as gs
from qftopt.synthesis.local_solve import PASSES

CERTIFY_BOXES = 400_000
"""Boxes of every certification of a certified synthesis together, by default (with the
``serial`` executor the certifier examined 699 to 425 228 boxes of the 15 posed problems of the
literature battery within the former 120 s of certification: docs/literature.md)."""


@dataclass
class SolveOptions:
    """Options of :func:`qftopt.synthesis.rounds.solve`.

    Attributes
    ----------
    starts : int
        Starts chosen by the global phase, besides the reference designs and initial values.
    screen_points : int
        Points of the box the global phase scores first (a scrambled Sobol' sequence); its
        wider screen, when it goes on, has :func:`qftopt.synthesis.basins.screen_points`.
    seed : int
    max_rounds : int
        Exchange rounds.
    coarse_points_per_decade : int or None
        First-round grid density (default: each spec's ``omega.points_per_decade``, else 10).
    max_seconds : float or None
        Time limit; the best verified design so far is returned when it is hit.
    near_db : float
        Samples with a margin below this (dB) at a start enter the NLP.
    round_random_members : int
        Random members per scenario of the quick checks between rounds (the final verdict
        always uses the spec's ``check`` settings, and so does the round after a quick check
        that missed by at most :data:`NEAR_MISS_TOLERANCES` checker tolerances).
    ipopt : dict
        Extra Ipopt options.
    progress : callable or None
        Called with a dict per round.
    parallel : bool
        Judge the reference designs in a second process while optimizing, and run the global
        phase's starts without shared rows in forked workers while this process runs those with
        shared rows (:class:`qftopt.common.workers.Forked`).
    workers : int or None
        With ``parallel``: processes for those local solves, this one included (default: one
        per core). The answer is the same for any number.
    mode : str
        ``"dense"`` (default): design frequencies are only the first samples, exchange rounds
        add the checker's worst dense points, the answer is the verified optimum (dense range
        and stability). ``"design"``: each spec only at its ``design_frequencies`` (specs
        without them stay dense), as a published QFT design poses it.
    stability_degree : float or None
        Every closed-loop pole of every sampled member left of ``−stability_degree`` (1/s),
        where the family allows it. Default: :data:`qftopt.spec.format.DEFAULT_DEGREE_FRACTION` times the lowest
        frequency of any spec range.
    reference_starts : bool
        Use the spec's reference designs as starts, for the objective's scale and as the
        answer when one the checker accepts is cheaper than the optimum (default). ``False``:
        the references are only judged and compared, as for a user who has none.
    certify : bool
        Certify the verified optimum (:func:`qftopt.certify.certify`); each counterexample
        enters the exchange and the problem is solved again, until the design is certified or
        the certification budget (the spec's ``certify:`` section) runs out
        (:mod:`qftopt.synthesis.certified`).
    certify_settings : CertifySettings or None
        Overrides the spec's ``certify:`` section.
    certify_boxes : int
        With ``certify``: boxes of every certification of the run together (the first at most
        half of them), the budget that decides the answer (:mod:`qftopt.synthesis.certified`);
        ``certify.max_boxes`` bounds each certification, ``certify.max_seconds`` is a safety
        limit over all of them.
    local_passes : int
        Constraint-generation passes of one local solve at most
        (:mod:`qftopt.synthesis.local_solve`): each adds the samples the last solution violates.
    """

    starts: int = 6
    screen_points: int = gs.SCREEN_POINTS
    seed: int = 0
    max_rounds: int = 12
    coarse_points_per_decade: int | None = None
    max_seconds: float | None = None
    near_db: float = 3.0
    round_random_members: int = 200
    ipopt: dict = field(default_factory=dict)
    progress: Callable | None = None
    parallel: bool = True
    workers: int | None = None
    mode: str = "dense"
    stability_degree: float | None = None
    reference_starts: bool = True
    certify: bool = False
    certify_settings: Any = None
    certify_boxes: int = CERTIFY_BOXES
    local_passes: int = PASSES
