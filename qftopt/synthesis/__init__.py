"""The optimizer (CasADi and Ipopt): the sampled NLP (:mod:`~qftopt.synthesis.nlp`), the Ipopt
problem on the active samples (:mod:`~qftopt.synthesis.active_nlp`), closed-loop stability as
constraints (:mod:`~qftopt.synthesis.nlp_stability`), the exchange engine
(:mod:`~qftopt.synthesis.exchange`: the samples of :mod:`~qftopt.synthesis.samples` and the
local solves of :mod:`~qftopt.synthesis.local_solve`), the starts and the global phase that
chooses them (:mod:`~qftopt.synthesis.starts`, :mod:`~qftopt.synthesis.global_search`), the
multi-start exchange rounds that end in the checker's verdict (:mod:`~qftopt.synthesis.rounds`,
with :mod:`~qftopt.synthesis.options` and :mod:`~qftopt.synthesis.outcome`), the proof of
infeasibility (:mod:`~qftopt.synthesis.infeasibility`) and certified synthesis
(:mod:`~qftopt.synthesis.certified`).
"""
