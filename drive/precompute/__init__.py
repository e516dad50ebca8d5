"""What is computed once ahead of training: ``drive-features`` (the feature anticipators' DAD-layout features)
and ``drive-cache build`` (the environment's on-disk bottom-up cache)."""
