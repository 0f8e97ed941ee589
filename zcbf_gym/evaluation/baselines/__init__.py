"""Adapters that turn the paper's baseline methods into runnable evaluation methods.

``ground_truth``: MPC-Base's full-knowledge obstacle ellipses (evaluation only). The
NMPC-CBF baseline needs no adapter: its learned barrier is a filter
(:class:`~zcbf_gym.control.learned_cbf.LearnedCBFFilter`) that
:class:`~zcbf_gym.wrappers.SafetyFilterWrapper` drives like the paper's filters.
"""
