"""The optimizer (CasADi and Ipopt): the sampled NLP (:mod:`~qftopt.synthesis.nlp`), the Ipopt
problem on the active samples (:mod:`~qftopt.synthesis.active_nlp`), closed-loop stability as
constraints (:mod:`~qftopt.synthesis.nlp_stability`), the global phase that chooses the starts
(:mod:`~qftopt.synthesis.global_search`), the multi-start exchange rounds that end in the
checker's verdict (:mod:`~qftopt.synthesis.rounds`), the proof of infeasibility
(:mod:`~qftopt.synthesis.infeasibility`) and certified synthesis
(:mod:`~qftopt.synthesis.certified`).
"""
