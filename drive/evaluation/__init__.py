"""Metrics and reports. The metric functions are pure (NumPy in, numbers out) so that training can use them
for validation and the scripts and notebooks for reporting.

The public face is the protocol layer: ``from drive.evaluation import evaluate``. Importing it loads NumPy and
scikit-learn only (no torch, OpenCV, gymnasium or matplotlib); the report, saliency and sweep modules are imported
from their own submodules.
"""

from .protocols import PROTOCOL_NAMES, PROTOCOLS, describe, evaluate

__all__ = ["PROTOCOLS", "PROTOCOL_NAMES", "describe", "evaluate"]
