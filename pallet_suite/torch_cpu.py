"""Torch on the CPU as this project runs it: subnormal floats flushed to zero.

Trained weights drive some activations and gradients into the subnormal range (below about
1.2e-38), where x86 arithmetic runs many times slower: one behaviour-cloning step of the trained
paper policy took 0.81 s instead of 0.25 s. Flushing them to zero changes no result of these
networks measurably. Every module that runs torch imports this one (the mask networks and
`pallet_suite.train`); importing `pallet_suite` alone does not (it needs no torch).
"""
import torch

torch.set_flush_denormal(True)
