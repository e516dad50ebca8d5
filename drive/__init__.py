"""drive: traffic accident anticipation from dashcam video (DRIVE-style attention + reinforced anticipation).

Sub-packages, with imports pointing one way:
data -> vision -> env -> agent -> training -> evaluation -> visualization.
"""

__version__ = "0.1.0"
