"""The sampled problem of the exchange: members × per-spec frequencies, with data for every candidate.

The semi-infinite problem (every member of the family, every frequency of each spec's range)
is approximated by finitely many samples; the exchange adds the checker's critical points and
the certifier's counterexamples to them (:mod:`qftopt.synthesis.exchange`). This module holds
the samples and the questions asked of them at a design: which rows bind, the worst sampled
margin, and which samples an infeasibility proof encloses.
"""

from __future__ import annotations

import numpy as np

from qftopt.kinds import kind_of
from qftopt.spec import members as mem
from qftopt.spec.format import Spec
from qftopt.synthesis.nlp import SampleSet, Scaling, SpecModel
from qftopt.synthesis.response_nlp import StepModel, channel_models

PROOF_NEAR_DB, PROOF_SPREAD_MEMBERS, PROOF_SAMPLES = 3.0, 3, 200
"""The infeasibility proof's samples: per spec at most PROOF_SAMPLES of those within
PROOF_NEAR_DB of the least-violation design's worst, the most violated first (for a spread,
the PROOF_SPREAD_MEMBERS highest and lowest members at its worst frequencies). A proof on
fewer samples is as much a proof, and each box costs less."""


class Samples:
    """The sampled problem: members × per-spec frequencies, with data for every candidate.

    Parameters
    ----------
    spec : Spec
    scaling : Scaling
    family : Family
        The sampled members (every spec is sampled on all of them).
    omegas : list of arrays
        Per spec, its sampled frequencies (rad/s).
    frozen : list of bool
        Per spec: its frequencies stay as given (design mode, a spec with
        ``design_frequencies``); members are still exchanged.

    x_ref : array, optional
        The reference design (scaled) of the step channels' time scales (default: the box's
        centre).
    points_per_decade : int
        The margins channels' first grid density.

    Attributes
    ----------
    sets : list of SampleSet
        Per spec, the candidate samples with their data rows; the response specs' channels
        follow the frequency specs (:meth:`channel`).
    channels : list of tuple
        ``(response index, channel name)`` of each set after the frequency specs'.
    backoff_db : dict
        Spec index → dB: that spec's samples ask this much margin beyond the spec (certified
        synthesis: room for the proof). Change it with :meth:`set_backoff`.
    """

    def __init__(self, spec: Spec, scaling: Scaling, family: mem.Family, omegas: list, frozen: list,
                 x_ref: np.ndarray | None = None, points_per_decade: int = 10):
        self.spec = spec
        self.scaling = scaling
        self.models = [SpecModel(spec, item, scaling) for item in spec.specs]
        self.family = family
        self.omegas = [np.unique(w) for w in omegas]
        self.frozen = list(frozen)
        # the response specs' channels follow the frequency specs (:meth:`channel`)
        if x_ref is None:
            lo, hi = scaling.bounds()
            x_ref = 0.5 * (lo + hi)
        channels = channel_models(spec, scaling, x_ref, family, points_per_decade)
        self.channels = [(j, name) for j, name, _, _ in channels]
        self.models += [m for _, _, m, _ in channels]
        self.omegas += [np.unique(w) for _, _, _, w in channels]
        self.frozen += [False] * len(channels)
        self.sets: list[SampleSet] = []
        self.backoff_db: dict = {}
        self._rebuild()

    def _rebuild(self) -> None:
        def bound(k, m, w):  # the allowed level whose margins are the back-off smaller
            return kind_of(m.item).tightened(m.bound_db(w), self.backoff_db.get(k, 0.0))

        n_freq = len(self.spec.specs)
        # a model of an expression's frequency response is evaluated by numpy at a design (the
        # family's), a step model by its own CasADi function (no family)
        self.sets = [SampleSet(m, w, len(self.family), m.data(self.family, w),
                               bound(k, m, w) if k < n_freq else m.bound_db(w),
                               self.family if isinstance(m, SpecModel) else None)
                     for k, (m, w) in enumerate(zip(self.models, self.omegas))]

    def lowest_frequency(self) -> float:
        """The lowest frequency any spec constrains (rad/s): a frequency spec's range, a margins
        channel's samples, or one over a step channel's horizon."""
        lows = [item.omega.min for item in self.spec.specs]
        for m, w in zip(self.models[len(self.spec.specs):], self.omegas[len(self.spec.specs):]):
            lows.append(1.0 / m.horizon if isinstance(m, StepModel) else float(w[w > 0].min()))
        return min(lows)

    def channel(self, response: int, name: str) -> int:
        """The sample set index of a response spec's channel (``None`` if it has no such channel)."""
        for k, key in enumerate(self.channels):
            if key == (response, name):
                return len(self.spec.specs) + k
        return None

    @property
    def candidates(self) -> int:
        """Candidate samples over every spec."""
        return int(sum(len(s.data) for s in self.sets))

    def add(self, members: mem.Family | None, freqs: dict) -> int:
        """Add members (to every spec) and frequencies (per spec index); returns how many are new."""
        added = 0
        if members is not None and len(members):
            before = len(self.family)
            self.family = mem.dedupe(mem.concat([self.family, members]))
            added += len(self.family) - before
        for k, ws in freqs.items():
            if self.frozen[k]:
                continue  # design mode: only the listed frequencies
            new = np.setdiff1d(np.round(ws, 12), np.round(self.omegas[k], 12))
            if len(new):
                self.omegas[k] = np.unique(np.concatenate([self.omegas[k], new]))
                added += len(new)
        if added:
            self._rebuild()
        return added

    def set_backoff(self, backoff_db: dict) -> None:
        """Ask each spec index of ``backoff_db`` that much margin (dB) beyond the spec; the
        others none."""
        self.backoff_db = dict(backoff_db)
        self._rebuild()

    def select(self, x: np.ndarray, near_db: float, lv: float = 0.0, spread_k: int = 2) -> list:
        """Rows of every sample set that bind or nearly bind at ``x``.

        Margins below ``near_db`` (``lv`` is added to margins in the least-violation problem),
        chosen by each spec's kind (:meth:`~qftopt.kinds.base.Kind.select`; ``spread_k``
        members each side for a spread).

        Returns
        -------
        list of int arrays
            Per spec, flat sample indices (member-major).
        """
        return [kind_of(ss.model.item).select(ss, ss.values_db(x), near_db, lv, spread_k) for ss in self.sets]

    def worst_margin(self, x: np.ndarray) -> float:
        """Smallest margin over every candidate sample at ``x`` (dB)."""
        return float(min(np.min(ss.margins(x)) for ss in self.sets))

    def proof_sets(self, x: np.ndarray) -> list:
        """The samples that bind the least-violation design ``x``, for an infeasibility proof.

        A proof on a subset of the samples holds for all of them, and for the family. The response
        specs' channels have no enclosures: a proof uses the frequency specs' samples only.

        Returns
        -------
        list of SampleSet
            Without the member data a proof does not need (no ``family``).
        """
        t = -self.worst_margin(x)
        rows = self.select(x, PROOF_NEAR_DB, t, spread_k=PROOF_SPREAD_MEMBERS)
        sets = []
        for ss, r in zip(self.sets[:len(self.spec.specs)], rows):
            if not len(r):
                continue
            cols, n_members, r = kind_of(ss.model.item).proof_rows(len(ss.omega), r, ss.margins(x), PROOF_SAMPLES,
                                                                   PROOF_SPREAD_MEMBERS)
            sets.append(SampleSet(ss.model, ss.omega[cols], n_members, ss.data[r], ss.bound[cols]))
        return sets
