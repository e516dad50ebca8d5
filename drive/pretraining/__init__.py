"""Saliency pretraining: the network every other learner reads, fitted first to a dataset's attention maps
(``drive-train-saliency``, and the first stage of ``drive-train`` and ``drive-features`` when no
``saliency.checkpoint`` is given)."""
