"""The optimizer (CasADi and Ipopt): the sampled NLP (:mod:`~qftopt.synthesis.rounds.nlp`), the Ipopt
problem on the active samples (:mod:`~qftopt.synthesis.rounds.active_nlp`), closed-loop stability as
constraints (:mod:`~qftopt.synthesis.rounds.nlp_stability`), and the multi-start exchange rounds that
end in the checker's verdict (:mod:`~qftopt.synthesis.rounds`).
"""
