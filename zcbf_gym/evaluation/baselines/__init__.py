"""Adapters that turn the paper's baseline methods into runnable evaluation methods.

``ground_truth``: MPC-Base's full-knowledge obstacle ellipses (evaluation only).
``learned``: the env wrapper of the online-learned barrier (NMPC-CBF baseline).
"""
