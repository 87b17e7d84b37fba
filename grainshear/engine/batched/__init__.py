"""The batched backend: many replicas of one (Sigma, L) point advanced together by NVIDIA Warp kernels, on an
NVIDIA GPU when there is one and on the CPU otherwise, from the same kernel source (:mod:`.kernels`).

Importing this package does not import Warp; :mod:`.stepper` does, when a batch is built.
"""
